"""``MonsterRoomEnv``: one Monster Room as a gymnasium environment (``igx/MonsterRoom1-v0``, ...).

Rules: ``episode.py`` (episode start), ``rules.py`` (rewards, endings), ``expert.py`` (the expert),
``frames.py`` (the image), ``game.py`` (engine configuration); each docstring notes its departures
from the original. Observation, a ``Dict``:

* ``image``: uint8 (1, 84, 84) grayscale (departure: uint8, not float in [0, 1]);
* ``expert``: the waypoint expert's action for the current state (0 forward, 1 left, 2 right, 3 use);
* ``step``: actions taken in this episode (0 after reset, at most 72).

``reset(seed=s)`` seeds the env's generator exactly as ``make_vec(id, [s])`` seeds its env 0, so
both paths start the same episodes. ``reset(options={"side": k})`` forces the monster side (the
draws are made as usual, then the side is replaced), for pictures and tests. ``info`` of reset
holds ``side`` and ``engine_seed``; ``info`` of step holds ``success`` (the exit was used) and
``ending`` (``"death"``, ``"exit"``, ``"timeout"``, an early-stop rule, or None).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from environments.vizdoom import resolve_vizdoom_id
from environments.vizdoom.episode import MonsterRoomEpisode, draw_episode_start
from environments.vizdoom.frames import IMAGE_SHAPE
from environments.vizdoom.game import NUM_ACTIONS, SCREEN_HEIGHT, SCREEN_WIDTH, DoomRoom
from environments.vizdoom.rules import MAX_STEPS
from environments.vizdoom.wad import wad_path


def observation_space() -> spaces.Dict:
    return spaces.Dict({
        "image": spaces.Box(low=0, high=255, shape=IMAGE_SHAPE, dtype=np.uint8),
        "expert": spaces.Discrete(NUM_ACTIONS),
        "step": spaces.Discrete(MAX_STEPS + 1),
    })


class MonsterRoomEnv(gymnasium.Env):
    """One Monster Room (``env_id``: ``"monster_room_1"``, ``"monster_room_2"`` or a gymnasium id)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 35 / 8}  # Doom's 35 tics/s, 8 tics per step

    def __init__(self, env_id: str = "monster_room_1", render_mode: str | None = None,
                 engine_core: int | None = None):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.env_id = resolve_vizdoom_id(env_id)
        self.render_mode = render_mode
        self.observation_space = observation_space()
        self.action_space = spaces.Discrete(NUM_ACTIONS)
        self.room = DoomRoom(wad_path(self.env_id), engine_core=engine_core)
        self.episode = MonsterRoomEpisode(self.env_id, self.room)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        start = draw_episode_start(self.np_random)
        if options and "side" in options:
            start = replace(start, side=int(options["side"]))
        obs = self.episode.begin(start)
        return obs, {"side": start.side, "engine_seed": start.engine_seed}

    def step(self, action):
        result = self.episode.step(int(action))
        info = {"success": result.success, "ending": result.ending}
        return result.obs, result.reward, result.terminated, result.truncated, info

    def render(self) -> np.ndarray | None:
        """The last 320x240 RGB screen (zeros once an episode has ended), in ``rgb_array`` mode."""
        if self.render_mode != "rgb_array":
            return None
        reading = self.episode.last_reading
        if reading is None or reading.screen is None:
            return np.zeros((SCREEN_HEIGHT, SCREEN_WIDTH, 3), dtype=np.uint8)
        return reading.screen.copy()

    def close(self) -> None:
        if getattr(self, "room", None) is not None:
            self.room.close()
            self.room = None
        super().close()
