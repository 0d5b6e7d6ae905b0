"""``MinigridVecEnv``: N copies of one paper map stepped together as numpy arrays.

It follows exactly the rules of ``environments.minigrid.env.ImpossiblyGoodEnv`` (same observations,
rewards, terminations, truncations and expert labels for the same seeds; a replay test proves it),
but keeps every env's grid as an encoded array (N, cells, 3) and answers with table lookups:

* moves from a pose transition table, the 3x3 view from a per-pose table of view cells, Minigrid's
  occlusion from a 512-entry table of opaque-cell patterns;
* expert labels from per-layout tables (``layouts.LayoutBank``): the pristine map's table for each
  goal colour is computed once; an env whose grid changed (a ball picked up or dropped, a door
  opened by ``toggle``) switches to the table of its new layout, computed once per layout.

Per-env Python runs only on rare events: pickups, drops, toggled doors and episode resets (each env
draws its next episode from its own generator, the numbers of ``episode.draw_episode``, exactly as
the gymnasium env does; it draws them ``DRAWS_AHEAD`` episodes at a time, ``episode.draw_episodes``,
and keeps the ones not used yet in its state). Ended episodes are reset in the same step
(``info["final_obs"]`` keeps their last observation), as gymnasium's ``SyncVectorEnv`` does with
``AutoresetMode.SAME_STEP``.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from environments.base import Seed, checked_actions, checked_envs, make_generator
from environments.minigrid.encoding import (
    BALL, DOOR, DOOR_CLOSED, DOOR_OPEN, EMPTY, GREY, NUM_ACTIONS, WALL, goal_color_id, passable_of_encoding,
)
from environments.minigrid.episode import DRAWS_PER_EPISODE, draw_episodes
from environments.minigrid.expert import DONE, DROP, FORWARD, PICKUP, TOGGLE
from environments.minigrid.layouts import LayoutBank
from environments.minigrid.maps import get_map
from environments.minigrid.tables import AGENT_VIEW_INDEX, STAY, VISIBILITY, map_tables

OBSERVATION_KEYS = ("image", "observed_color", "expert", "step")
_ACTION_COLUMN = np.array([0, 1, 2, STAY, STAY, STAY, STAY], dtype=np.int64)  # next_pose column per action
_PATTERN_WEIGHTS = (1 << np.arange(9)).astype(np.int64)
_EMPTY_CELL = np.array([EMPTY, 0, 0], dtype=np.uint8)
_STATE_ARRAYS = ("cells", "passable", "pose", "goal", "carrying", "step_count", "observed_color",
                 "episode_draws", "draws_used")  # per env
# episode starts drawn per call of the generator: one call for 32 episodes costs about what one
# episode's three calls do (an episode's draws: ~9 us as three calls, ~0.3 us drawn 32 ahead)
DRAWS_AHEAD = 32
_GOAL_COLOR_IDS = np.array([goal_color_id(0), goal_color_id(1)], dtype=np.uint8)  # red 0, blue 2


class MinigridVecEnv:
    """``environments.base.VecEnv`` over one map; ``map_id`` is an igx id or any gymnasium id of it."""

    num_actions = NUM_ACTIONS
    observation_keys = OBSERVATION_KEYS

    def __init__(self, map_id: str, seeds: Sequence[Seed]):
        self.spec = get_map(map_id)
        self.map_id = self.spec.id
        self.tables = map_tables(self.spec.id)
        self.max_steps = self.spec.max_steps
        self.num_envs = len(seeds)
        self.rngs = [make_generator(seed) for seed in seeds]
        self.layouts = LayoutBank(self.tables)
        n, cells = self.num_envs, self.tables.num_cells
        self._all = np.arange(n)
        self.cells = np.zeros((n, cells, 3), dtype=np.uint8)  # encoded grid of every env
        self.passable = np.zeros((n, cells), dtype=bool)
        self.pose = np.zeros(n, dtype=np.int64)  # cell * 4 + direction
        self.goal = np.zeros(n, dtype=np.int64)  # 0 red, 1 blue
        self.carrying = np.zeros(n, dtype=bool)  # only balls can be carried, all of the goal colour
        self.step_count = np.zeros(n, dtype=np.int64)
        self.observed_color = np.full(n, GREY, dtype=np.int64)
        self.layout = np.zeros(n, dtype=np.int64)  # row of self.layouts for the env's current grid
        # each env's next episode starts, drawn ahead from its generator (which stands after them);
        # draws_used of them are spent, DRAWS_AHEAD: none left (a fresh env draws on its first reset)
        self.episode_draws = np.zeros((n, DRAWS_AHEAD, DRAWS_PER_EPISODE), dtype=np.int8)
        self.draws_used = np.full(n, DRAWS_AHEAD, dtype=np.int64)
        height = self.spec.height
        self.start_poses = np.array([(x * height + y) * 4 for x, y in self.spec.start_cells], dtype=np.int64)

    # -- the VecEnv protocol --------------------------------------------------------------------------

    def reset(self) -> dict[str, np.ndarray]:
        self._start_episodes(self._all)
        return self._observe(self._all)

    def step(self, actions: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One action per env (int64 (N,)); ended episodes restart in the same step (see the module)."""
        return self._step_some(self._all, checked_actions(actions, self.num_envs, NUM_ACTIONS))

    def step_envs(self, envs: np.ndarray, actions: np.ndarray):
        """`step` for the envs `envs` only (increasing indices, (M,)), one action each; the others
        do not move. Every array returned has their M rows, in their order."""
        envs = checked_envs(envs, self.num_envs)
        return self._step_some(envs, checked_actions(actions, len(envs), NUM_ACTIONS))

    def _step_some(self, envs: np.ndarray, actions: np.ndarray):
        front = self.tables.front_cell[self.pose[envs]]
        front_obj = self.cells[envs, front, 0]
        self._apply_grid_actions(envs, actions, front, front_obj)
        self._move(envs, actions, front)
        self.step_count[envs] += 1
        steps = self.step_count[envs]
        terminated = (actions == TOGGLE) | (actions == DONE)
        success = (actions == DONE) & self.tables.at_goal[self.goal[envs], self.tables.cell_of_pose[self.pose[envs]]]
        reward = np.where(success, 1.0 - 0.9 * steps / self.max_steps, 0.0).astype(np.float32)
        truncated = ~terminated & (steps >= self.max_steps)
        obs = self._observe(envs)
        final_obs = {key: value.copy() for key, value in obs.items()}
        ended = np.flatnonzero(terminated | truncated)
        if len(ended):
            self._start_episodes(envs[ended])
            for key, value in self._observe(envs[ended]).items():
                obs[key][ended] = value
        return obs, reward, terminated, truncated, {"final_obs": final_obs, "success": success}

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue exactly; the expert tables are rebuilt from the grids."""
        return {
            "map_id": self.map_id,
            "num_envs": self.num_envs,
            "cells": self.cells.copy(),
            "pose": self.pose.copy(),
            "goal": self.goal.copy(),
            "carrying": self.carrying.copy(),
            "step_count": self.step_count.copy(),
            "observed_color": self.observed_color.copy(),
            "rng_states": [rng.bit_generator.state for rng in self.rngs],
            "episode_draws": self.episode_draws.copy(),
            "draws_used": self.draws_used.copy(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state["map_id"] != self.map_id or state["num_envs"] != self.num_envs:
            raise ValueError(f"state of {state['map_id']} x{state['num_envs']} cannot load into "
                             f"{self.map_id} x{self.num_envs}")
        self.cells[:] = state["cells"]
        self.passable[:] = passable_of_encoding(self.cells)
        for name in ("pose", "goal", "carrying", "step_count", "observed_color"):
            getattr(self, name)[:] = state[name]
        for rng, rng_state in zip(self.rngs, state["rng_states"], strict=True):
            rng.bit_generator.state = rng_state
        # a state saved before draws were kept ahead has none: the generator's state is the next draw
        self.episode_draws[:] = state.get("episode_draws", 0)
        self.draws_used[:] = state.get("draws_used", DRAWS_AHEAD)
        self.layout[:] = [self.layouts.row_for(g, p) for g, p in zip(self.goal, self.passable)]

    # -- several env sets stepped as one ---------------------------------------------------------------

    @property
    def join_key(self) -> str:
        """Env sets of equal join keys can be stepped as one (`joining`): those of one map."""
        return self.map_id

    @classmethod
    def joining(cls, parts: Sequence["MinigridVecEnv"]) -> "MinigridVecEnv":
        """An env set as large as `parts` together (one map), to step them all in one call: envs
        never interact and each draws only from its own generator, so every env steps exactly as
        it would in its own set. `join` takes the parts' state in, `split` gives it back."""
        if len({part.map_id for part in parts}) != 1:
            raise ValueError("only env sets of one map can be stepped as one")
        return cls(parts[0].map_id, [0] * sum(part.num_envs for part in parts))

    def join(self, parts: Sequence["MinigridVecEnv"]) -> None:
        """Continue from the parts' state, in order; their generators (the objects) come along."""
        rows = self._rows_of(parts)
        self.rngs = [rng for part in parts for rng in part.rngs]
        for part, part_rows in zip(parts, rows):
            for name in _STATE_ARRAYS:
                getattr(self, name)[part_rows] = getattr(part, name)
        self.layout[:] = [self.layouts.row_for(g, p) for g, p in zip(self.goal, self.passable)]

    def split(self, parts: Sequence["MinigridVecEnv"]) -> None:
        """Hand the state back to the parts (the inverse of `join`)."""
        for part, part_rows in zip(parts, self._rows_of(parts)):
            for name in _STATE_ARRAYS:
                getattr(part, name)[:] = getattr(self, name)[part_rows]
            part.layout[:] = [part.layouts.row_for(g, p) for g, p in zip(part.goal, part.passable)]

    def _rows_of(self, parts: Sequence["MinigridVecEnv"]) -> list[slice]:
        ends = np.cumsum([0] + [part.num_envs for part in parts])
        if ends[-1] != self.num_envs:
            raise ValueError(f"parts of {ends[-1]} envs do not fill an env set of {self.num_envs}")
        return [slice(int(a), int(b)) for a, b in zip(ends[:-1], ends[1:])]

    # -- dynamics -------------------------------------------------------------------------------------

    def _move(self, envs: np.ndarray, actions: np.ndarray, front: np.ndarray) -> None:
        """Turns always; forward only into a passable front cell (Minigrid's ``can_overlap``)."""
        pose = self.pose[envs]
        blocked = (actions == FORWARD) & ~self.passable[envs, front]
        moved = self.tables.next_pose[pose, _ACTION_COLUMN[actions]]
        self.pose[envs] = np.where(blocked, pose, moved)

    def _apply_grid_actions(self, envs: np.ndarray, actions: np.ndarray, front: np.ndarray,
                            front_obj: np.ndarray) -> None:
        """Pickup, drop and toggle: the only actions that change a grid, handled env by env (rare);
        row r of the arrays is env envs[r]."""
        carrying = self.carrying[envs]
        picks = (actions == PICKUP) & (front_obj == BALL) & ~carrying
        drops = (actions == DROP) & (front_obj == EMPTY) & carrying
        toggles = (actions == TOGGLE) & (front_obj == DOOR)
        changed = np.flatnonzero(picks | drops | toggles)
        for row in changed:
            i, cell = envs[row], front[row]
            if picks[row]:
                self.cells[i, cell] = _EMPTY_CELL
                self.carrying[i] = True
            elif drops[row]:
                self.cells[i, cell] = (BALL, _GOAL_COLOR_IDS[self.goal[i]], 0)
                self.carrying[i] = False
            else:  # Minigrid's Door.toggle flips an unlocked door
                state = self.cells[i, cell, 2]
                self.cells[i, cell, 2] = DOOR_OPEN if state == DOOR_CLOSED else DOOR_CLOSED
            self.passable[i, cell] = passable_of_encoding(self.cells[i, cell])
            self.layout[i] = self.layouts.row_for(self.goal[i], self.passable[i])

    def _start_episodes(self, envs: np.ndarray) -> None:
        for i in envs[self.draws_used[envs] == DRAWS_AHEAD]:
            self.episode_draws[i] = draw_episodes(self.rngs[i], self.spec, DRAWS_AHEAD)
            self.draws_used[i] = 0
        drawn = self.episode_draws[envs, self.draws_used[envs]].astype(np.int64)  # (M, 3)
        self.draws_used[envs] += 1
        goals = drawn[:, 0]
        self.pose[envs] = self.start_poses[drawn[:, 1]] + drawn[:, 2]
        self.goal[envs] = goals
        self.cells[envs] = self.tables.templates[goals]
        self.passable[envs] = self.tables.pristine_passable
        self.layout[envs] = goals  # rows 0 and 1 of the bank are the pristine layouts
        self.carrying[envs] = False
        self.step_count[envs] = 0
        self.observed_color[envs] = GREY

    # -- observations ---------------------------------------------------------------------------------

    def _observe(self, envs: np.ndarray) -> dict[str, np.ndarray]:
        """Observations of ``envs`` (and the remembered colour updated from what they see)."""
        pose = self.pose[envs]
        # (M, 9, 3): each env's 9 view cells, gathered as rows of the (N * cells, 3) grid by one
        # flat index; np.take along one axis runs 2.4x faster than indexing with (env, cell) pairs
        cells = np.take(self.tables.view_cells, pose, axis=0) + (envs * self.tables.num_cells)[:, None]
        view = np.take(self.cells.reshape(-1, 3), cells.reshape(-1), axis=0).reshape(len(envs), -1, 3)
        obj = view[:, :, 0]
        opaque = (obj == WALL) | ((obj == DOOR) & (view[:, :, 2] != DOOR_OPEN))
        visible = np.take(VISIBILITY, opaque @ _PATTERN_WEIGHTS, axis=0)
        view *= visible[:, :, None]
        # The agent's own cell shows what it carries (Minigrid draws the carried object there).
        carrying = self.carrying[envs]
        view[:, AGENT_VIEW_INDEX, 0] = np.where(carrying, BALL, EMPTY)
        view[:, AGENT_VIEW_INDEX, 1] = np.where(carrying, _GOAL_COLOR_IDS[self.goal[envs]], 0)
        view[:, AGENT_VIEW_INDEX, 2] = 0
        self._remember_color(envs, view)
        return {
            "image": view.reshape(len(envs), 3, 3, 3),
            "observed_color": self.observed_color[envs].copy(),
            "expert": self.layouts.actions[self.layout[envs], pose].astype(np.int64),
            "step": self.step_count[envs].copy(),
        }

    def _remember_color(self, envs: np.ndarray, view: np.ndarray) -> None:
        """The colour of the first ball cell in view ([view_x][view_y] order, as numpy ``where``)."""
        is_ball = view[:, :, 0] == BALL
        first = is_ball.argmax(axis=1)
        seen = is_ball[np.arange(len(envs)), first]
        colors = view[np.arange(len(envs)), first, 1]
        self.observed_color[envs] = np.where(seen, colors, self.observed_color[envs])
