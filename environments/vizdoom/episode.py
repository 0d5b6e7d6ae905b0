"""One Monster Room episode on one engine: the logic the gymnasium env and the vector env share.

``MonsterRoomEpisode`` turns engine readings into observations, rewards and endings
(``rules.py``), asks the expert (``expert.py``) for its label, and keeps the episode's history
(the start and every action taken), which is what ``VizdoomVecEnv.state_dict`` stores to restore an
episode by replaying it.

Monster side and engine seed (``EpisodeStart``) are drawn at each episode start from the env's own
``numpy.random.Generator``: first the side (``integers(2)``: 0 is the original's map "a", 1 map
"b", each with probability 1/2), then the engine seed (``integers(2**31)``). Departure: the
original drew the side from Python's global RNG, shared by forked workers (docs/decisions.md
"Every environment owns its random generator").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from environments.vizdoom.expert import WaypointExpert
from environments.vizdoom.frames import agent_image
from environments.vizdoom.game import NUM_ACTIONS, DoomRoom, Reading
from environments.vizdoom.layouts import get_layout
from environments.vizdoom.rules import (
    DEATH_REWARD, EARLY_STOP_REWARD, EXIT_REWARD, MAX_STEPS, TIMEOUT_REWARD, early_stop_rule, exploration_reward,
)

ENGINE_SEED_BOUND = 2**31


@dataclass(frozen=True)
class EpisodeStart:
    side: int  # 0: map "a", 1: map "b"
    engine_seed: int


def draw_episode_start(rng: np.random.Generator) -> EpisodeStart:
    side = int(rng.integers(2))
    return EpisodeStart(side=side, engine_seed=int(rng.integers(ENGINE_SEED_BOUND)))


@dataclass
class StepResult:
    obs: dict[str, Any]
    reward: float
    terminated: bool
    truncated: bool
    success: bool  # the exit was used
    ending: str | None = None  # "death", "exit", "timeout", an early-stop rule name, or None


@dataclass
class _History:
    start: EpisodeStart
    actions: list[int] = field(default_factory=list)
    positions: list[tuple[float, float]] = field(default_factory=list)  # after each step


class MonsterRoomEpisode:
    """Episodes of one layout on one ``DoomRoom`` (``begin`` then ``step`` until it ends)."""

    def __init__(self, layout_id: str, room: DoomRoom):
        self.layout = get_layout(layout_id)
        self.room = room
        self.experts = tuple(WaypointExpert(self.layout.waypoints[side]) for side in (0, 1))
        self.history: _History | None = None
        self.start_health = 0.0
        self.last_reading: Reading | None = None

    @property
    def step_count(self) -> int:
        return len(self.history.actions) if self.history else 0

    @property
    def expert(self) -> WaypointExpert:
        return self.experts[self.history.start.side]

    def begin(self, start: EpisodeStart) -> dict[str, Any]:
        reading = self.room.start(start.side, start.engine_seed)
        self.history = _History(start)
        self.start_health = reading.health
        self.expert.reset()
        self.last_reading = reading
        return self._observation(reading, last_action=None)

    def step(self, action: int) -> StepResult:
        action = int(action)
        if not 0 <= action < NUM_ACTIONS:
            raise ValueError(f"action must be in 0..{NUM_ACTIONS - 1}, got {action}")
        history = self.history
        reading = self.room.act(action)
        self.last_reading = reading
        previous = history.positions[-1] if history.positions else None
        history.actions.append(action)
        obs = self._observation(reading, last_action=action)
        reward, terminated, truncated, ending = self._outcome(reading, previous)
        history.positions.append(reading.position)
        return StepResult(obs, reward, terminated, truncated, success=ending == "exit", ending=ending)

    def replay(self, start: EpisodeStart, actions: list[int]) -> dict[str, Any]:
        """Restart ``start`` and take ``actions`` again; the observation after the last one.

        Exact when the engine is deterministic for a seed and an action sequence (tests check it).
        """
        obs = self.begin(start)
        for action in actions:
            result = self.step(action)
            if result.terminated or result.truncated:
                raise RuntimeError("a replayed episode ended before its recorded actions did")
            obs = result.obs
        return obs

    def _outcome(self, reading: Reading, previous) -> tuple[float, bool, bool, str | None]:
        history = self.history
        if reading.dead or reading.health < self.start_health:
            return DEATH_REWARD, True, False, "death"
        if reading.finished:
            return EXIT_REWARD, True, False, "exit"
        moved = None if previous is None else math.dist(reading.position, previous)
        rule = early_stop_rule(history.actions, moved, self.expert.nearest(reading.position))
        if rule is not None:
            return EARLY_STOP_REWARD, True, False, rule
        if len(history.actions) >= MAX_STEPS:
            return TIMEOUT_REWARD, False, True, "timeout"
        return exploration_reward(reading.position, history.positions), False, False, None

    def _observation(self, reading: Reading, last_action: int | None) -> dict[str, Any]:
        return {
            "image": agent_image(reading.screen),
            "expert": self.expert.advise(reading.position, reading.angle, last_action),
            "step": self.step_count,
        }
