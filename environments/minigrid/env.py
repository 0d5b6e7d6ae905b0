"""The paper's "matching colour" Minigrid environment, as a Farama ``MiniGridEnv``.

The agent must walk to the door whose colour matches the balls and say ``done``. Only the privileged
expert knows the goal colour from the start; the agent learns it by seeing a ball.

Rules (docs/reference.md "Minigrid rules", with igx's departures from docs/decisions.md):

* 7 Minigrid actions: left, right, forward, pickup, drop, toggle, done. Pickup and drop work as in
  Minigrid (a ball can be carried, and dropped into an empty front cell).
* ``toggle`` does Minigrid's toggle (opens a door in front) and then ends the episode with reward 0.
* ``done`` ends the episode, paying ``1 - 0.9 * step_count / max_steps`` when the agent is 4-adjacent
  to the goal door (heading irrelevant), else 0. ``step_count`` counts this action.
* Departure: the time limit ``max_steps = 2*W*H`` is enforced, as a truncation (the original lost it
  under gym-minigrid >= 1.2). An episode ended by ``toggle``/``done`` on the last step is terminated,
  not truncated (``truncated`` is never True together with ``terminated``).
* ``agent_view_size=3``, ``see_through_walls=False``.
* Departure: reset draws goal colour, start cell, direction from ``self.np_random`` after seeding
  (see ``environments.minigrid.episode``), so ``reset(seed=s)`` is deterministic.

Observation (a ``Dict``; Minigrid's ``direction`` and ``mission`` are left out, obs and space alike):

* ``image``: uint8 (3, 3, 3), indexed [view_x][view_y][channel] as Minigrid encodes it;
* ``observed_color``: the remembered ball colour id, grey (5) until a ball is seen, then the colour of
  the first ball cell of the view in numpy ``where`` order;
* ``expert``: the privileged BFS expert's action for the current state (``expert.py``);
* ``step``: the step count (0 after reset).

``info["success"]`` is True on the step that ends an episode with ``done`` next to the goal door.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from minigrid.core.grid import Grid
from minigrid.core.mission import MissionSpace
from minigrid.core.world_object import Ball, Door, Wall
from minigrid.minigrid_env import MiniGridEnv

from environments.base import checked_action
from environments.minigrid.encoding import BALL, GREY, NUM_ACTIONS, VIEW_SIZE
from environments.minigrid.episode import draw_episode
from environments.minigrid.expert import DONE, TOGGLE, bfs_expert_action, goal_cells, passable_of_grid
from environments.minigrid.maps import GOAL_COLORS, get_map

MISSION = "go to the door of the balls' colour and say done"


class ImpossiblyGoodEnv(MiniGridEnv):
    """One paper map (``map_id``: an igx id such as ``"late_explore"`` or any of its gymnasium ids)."""

    def __init__(self, map_id: str = "late_explore", render_mode: str | None = None, **minigrid_kwargs: Any):
        self.map = get_map(map_id)
        super().__init__(
            mission_space=MissionSpace(mission_func=lambda: MISSION),
            width=self.map.width,
            height=self.map.height,
            max_steps=self.map.max_steps,
            see_through_walls=False,
            agent_view_size=VIEW_SIZE,
            render_mode=render_mode,
            **minigrid_kwargs,
        )
        self.observation_space = observation_space(self.map.max_steps)
        self.goal_color = GOAL_COLORS[0]
        self.observed_color = GREY
        self.episode_over = True  # until the first reset: stepping now is an error, not a no-op

    @property
    def goal_door(self) -> tuple[int, int]:
        return self.map.door(self.goal_color)

    def _gen_grid(self, width: int, height: int) -> None:
        start = draw_episode(self.np_random, self.map)
        self.goal_color = GOAL_COLORS[start.goal_index]
        self.grid = build_grid(self.map, self.goal_color)
        self.agent_pos = start.start
        self.agent_dir = start.direction
        self.mission = MISSION

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        minigrid_obs, info = super().reset(seed=seed, options=options)
        self.observed_color = GREY
        self.episode_over = False
        return self._observation(minigrid_obs["image"]), info

    def step(self, action):
        # Checked first: Minigrid counts the step before it rejects an unknown action.
        action = checked_action(action, self.episode_over, NUM_ACTIONS)
        # Minigrid's step moves, picks up, drops, toggles, counts the step and flags the time limit.
        minigrid_obs, _, _, at_time_limit, info = super().step(action)
        terminated = action in (TOGGLE, DONE)
        success = action == DONE and self.at_goal_door()
        reward = float(self._reward()) if success else 0.0
        truncated = bool(at_time_limit) and not terminated
        self.episode_over = terminated or truncated
        return self._observation(minigrid_obs["image"]), reward, terminated, truncated, {**info, "success": success}

    def at_goal_door(self) -> bool:
        return tuple(int(v) for v in self.agent_pos) in goal_cells(self.goal_door, self.width, self.height)

    def expert_action(self) -> int:
        """The expert's action now, searched on the current grid."""
        x, y = (int(v) for v in self.agent_pos)
        return bfs_expert_action(passable_of_grid(self.grid), (x, y, int(self.agent_dir)), self.goal_door)

    def _observation(self, image: np.ndarray) -> dict[str, Any]:
        balls_x, balls_y = np.where(image[:, :, 0] == BALL)
        if len(balls_x):
            self.observed_color = int(image[balls_x[0], balls_y[0], 1])
        return {
            "image": image,
            "observed_color": self.observed_color,
            "expert": self.expert_action(),
            "step": int(self.step_count),
        }


def observation_space(max_steps: int) -> spaces.Dict:
    return spaces.Dict({
        "image": spaces.Box(low=0, high=255, shape=(VIEW_SIZE, VIEW_SIZE, 3), dtype=np.uint8),
        "observed_color": spaces.Discrete(6),
        "expert": spaces.Discrete(NUM_ACTIONS),
        "step": spaces.Discrete(max_steps + 1),
    })


def build_grid(spec, goal_color: str) -> Grid:
    """The map as a Minigrid grid: grey border, coloured walls, balls of the goal colour, closed doors."""
    grid = Grid(spec.width, spec.height)
    grid.wall_rect(0, 0, spec.width, spec.height)
    for x, y, color in spec.walls:
        grid.set(x, y, Wall(color))
    for x, y in spec.balls:
        grid.set(x, y, Ball(goal_color))
    for color in ("red", "blue"):
        grid.set(*spec.door(color), Door(color, is_open=False, is_locked=False))
    return grid
