"""Exact reference values of the Minigrid maps: V_E and the agent-optimal upper bound V*_L.

V_E, the expert's expected return, comes from ``environments.minigrid.values`` (the module that owns
the expert). V*_L, labelled everywhere "agent-optimal upper bound (full memory)", is computed here.

What the dynamic program assumes
--------------------------------
* Returns are undiscounted; the episode has ``max_steps = 2*W*H`` actions at most. ``done`` as the
  k-th action pays ``1 - 0.9*k/max_steps`` next to the goal door and ends the episode; the time limit
  ends it with nothing.
* The agent knows the map, its own pose (x, y, heading) and the step count, and remembers whether it
  has seen a ball (full memory; the paper's network sees only its 3x3 view and the remembered colour,
  hence "upper bound"). Until a ball is seen its belief about the goal colour is 50/50: nothing else it
  observes depends on the colour (both doors are always drawn, balls are the only coloured clue).
  A ball is seen when it is in the 3x3 view as the gymnasium env computes it (Minigrid's visibility,
  ``agent_view_size=3``, ``see_through_walls=False``); ``ball_sighting_poses`` asks the env itself.
  Once seen, the colour is known for the rest of the episode.
* The state (step, knowledge, pose) is therefore a sufficient statistic of the history, and the
  backward induction below is exact over all history-dependent policies that use
  left/right/forward/done. The start distribution is the env's: start cell and heading uniform,
  colour 50/50, the first view already counting.

Why the other three actions cannot raise the value on these eight maps
-----------------------------------------------------------------------
* ``toggle`` ends the episode with 0 and ``done`` away from the goal door pays 0, while every value
  is >= 0, so ending early never beats going on (``done`` is in the DP anyway). Actions that change
  nothing (pickup with no ball ahead, drop with empty hands, forward into a wall) only waste a step,
  and a step later is never worth more (the pay falls with k and the horizon shrinks).
* ``pickup`` can only take a ball from the cell in front, and that cell is always visible (Minigrid's
  visibility spreads from the agent's own cell to the one ahead), so the colour is already known;
  ``drop`` needs a carried ball, hence an earlier pickup (a test checks that a ball ahead is always
  seen). From the first pickup on, the problem is
  deterministic: say ``done`` next to the goal door as early as possible. Picking up and dropping
  only change where balls are, so every move of such a plan is also a move on the grid with all
  balls removed, and the plan spends at least one more action (the pickup) not moving. From a known
  pose p the finish therefore comes no sooner than ``min(D(p), D_free(p) + 1) + 1`` actions on, where
  D and D_free are the fewest moves to the door with the balls in place and removed (D_free is a
  shortest path, so moving first on the original grid and picking up later is covered).
  Removing balls does shorten some paths (Single Branch by 1 move next to a ball, Open by up to 2 along
  the top row), so this is not vacuous: ``pickup_bound_value`` reruns the DP with every known-colour
  value raised to that bound, an upper bound on what pickup and drop could reach, and a test asserts
  it equals V*_L on all eight maps. So V*_L with all seven actions equals the value computed here.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from environments.minigrid.encoding import BALL, encode_map, passable_of_encoding
from environments.minigrid.expert import (
    DIR_TO_VEC,
    DONE,
    FORWARD,
    LEFT,
    RIGHT,
    UNREACHABLE,
    distances_to_goal,
    goal_cells,
)
from environments.minigrid.maps import GOAL_COLORS, MapSpec, get_map

ACTIONS = (LEFT, RIGHT, FORWARD, DONE)  # the Minigrid action of each column of the DP's action values
UNKNOWN = 2  # knowledge index of "no ball seen yet"; 0 and 1 are goal indices (red, blue)


@dataclass(frozen=True)
class PoseModel:
    """A map's motion and sights over flat pose indices ``np.ravel_multi_index((x, y, dir), (W, H, 4))``."""

    next_pose: np.ndarray  # int64 (P, 3): the pose after left, right, forward (blocked forward: stay)
    sees_ball: np.ndarray  # bool (P,): a ball is in the view from this pose
    at_door: np.ndarray  # bool (2, P): the cell is 4-adjacent to the door of goal index 0 (red), 1 (blue)
    start_poses: np.ndarray  # int64 (S,): the start distribution, uniform over these


@dataclass(frozen=True)
class Solution:
    """The DP's value-to-go for every (steps taken, knowledge, pose), and what it implies."""

    model: PoseModel
    max_steps: int
    values: np.ndarray  # float64 (max_steps + 1, 3, P); knowledge 0/1 = goal index known, 2 = unknown

    def start_value(self, pose: int, goal_index: int) -> float:
        """The optimal expected return from a start pose; the colour is known at once if a ball is in view."""
        knowledge = goal_index if self.model.sees_ball[pose] else UNKNOWN
        return float(self.values[0, knowledge, pose])

    def expected_start_value(self) -> float:
        return float(np.mean([self.start_value(p, c) for p in self.model.start_poses for c in (0, 1)]))

    def best_action(self, steps_taken: int, knowledge: int, pose: int) -> int:
        """A Minigrid action achieving the value (the first of left, right, forward, done on ties)."""
        q = action_values(self.model, self.values[steps_taken + 1], steps_taken, self.max_steps)
        return ACTIONS[int(np.argmax(q[knowledge, pose]))]


def expert_value(map_id: str) -> float:
    """V_E, from the module that owns the expert."""
    from environments.minigrid.values import expert_value as minigrid_expert_value

    return float(minigrid_expert_value(map_id))


def agent_optimal_value(map_id: str) -> float:
    """V*_L: the agent-optimal upper bound (full memory), averaged over the start distribution."""
    return solve(map_id).expected_start_value()


def informed_optimal_value(map_id: str) -> float:
    """The optimal return when the colour is known from the start: what the BFS expert should reach."""
    solution = solve(map_id)
    return float(np.mean([solution.values[0, c, p] for p in solution.model.start_poses for c in (0, 1)]))


@lru_cache(maxsize=None)
def solve(map_id: str, ball_shortcut_bound: bool = False) -> Solution:
    """Backward induction from the time limit (value 0) to step 0.

    With ``ball_shortcut_bound`` every known-colour value is raised to what the quickest conceivable
    pickup plan would pay (``ball_free_finish_steps``): an upper bound for the 7-action problem.
    """
    spec = get_map(map_id)
    model = pose_model(spec)
    shortcut_steps = ball_free_finish_steps(spec) if ball_shortcut_bound else None
    values = np.zeros((spec.max_steps + 1, 3, len(model.sees_ball)))
    for t in reversed(range(spec.max_steps)):
        values[t] = action_values(model, values[t + 1], t, spec.max_steps).max(axis=2)
        if shortcut_steps is not None:
            pickup_bound = finish_value(t + shortcut_steps, spec.max_steps)
            values[t, :UNKNOWN] = np.maximum(values[t, :UNKNOWN], pickup_bound)
    return Solution(model, spec.max_steps, values)


def action_values(model: PoseModel, next_values: np.ndarray, steps_taken: int, max_steps: int) -> np.ndarray:
    """float64 (3, P, 4): the value of each action of ``ACTIONS`` by (knowledge, pose), at ``steps_taken``.

    ``next_values`` (3, P) is the value-to-go one step later. Moving onto a pose that sees a ball
    reveals the colour: from unknown, the agent lands in either known state with probability 1/2.
    """
    done_pays = float(finish_value(np.array(steps_taken + 1), max_steps))
    q = np.empty((3, model.next_pose.shape[0], len(ACTIONS)))
    for goal_index in (0, 1):
        q[goal_index, :, :3] = next_values[goal_index][model.next_pose]
        q[goal_index, :, 3] = model.at_door[goal_index] * done_pays
    revealed = 0.5 * (next_values[0] + next_values[1])
    after = model.next_pose
    q[UNKNOWN, :, :3] = np.where(model.sees_ball[after], revealed[after], next_values[UNKNOWN][after])
    q[UNKNOWN, :, 3] = 0.5 * (model.at_door[0].astype(float) + model.at_door[1]) * done_pays
    return q


def pose_model(spec: MapSpec) -> PoseModel:
    shape = (spec.width, spec.height, 4)
    passable = passable_of_encoding(encode_map(spec, 0))  # walls, balls and closed doors block
    next_pose = np.empty((np.prod(shape), 3), dtype=np.int64)
    for x, y, d in np.ndindex(*shape):
        dx, dy = DIR_TO_VEC[d]
        ahead = (x + dx, y + dy) if _inside(spec, x + dx, y + dy) and passable[x + dx, y + dy] else (x, y)
        here = np.ravel_multi_index((x, y, d), shape)
        next_pose[here] = [
            np.ravel_multi_index((x, y, (d - 1) % 4), shape),
            np.ravel_multi_index((x, y, (d + 1) % 4), shape),
            np.ravel_multi_index((*ahead, d), shape),
        ]
    at_door = np.zeros((2, np.prod(shape)), dtype=bool)
    for goal_index, color in enumerate(GOAL_COLORS):
        for x, y in goal_cells(spec.door(color), spec.width, spec.height):
            at_door[goal_index, [np.ravel_multi_index((x, y, d), shape) for d in range(4)]] = True
    starts = [np.ravel_multi_index((x, y, d), shape) for x, y in spec.start_cells for d in range(4)]
    sees_ball = ball_sighting_poses(spec).reshape(-1)
    return PoseModel(next_pose, sees_ball, at_door, np.array(starts, dtype=np.int64))


def ball_sighting_poses(spec: MapSpec) -> np.ndarray:
    """bool (W, H, 4): where a ball is in the agent's view, as the gymnasium env's own observation says.

    The agent is put on every free cell with every heading of the pristine grid and the env renders
    its view (Minigrid's ``gen_obs``, with the env's view size and occlusion).
    """
    from environments.minigrid.env import ImpossiblyGoodEnv

    env = ImpossiblyGoodEnv(spec.id)
    env.reset(seed=0)  # builds the pristine grid; the colour drawn does not change where balls are
    passable = passable_of_encoding(encode_map(spec, 0))
    sees = np.zeros((spec.width, spec.height, 4), dtype=bool)
    for x, y, d in np.ndindex(*sees.shape):
        if passable[x, y]:
            env.agent_pos, env.agent_dir = (x, y), d
            sees[x, y, d] = bool((env.gen_obs()["image"][:, :, 0] == BALL).any())
    env.close()
    return sees


def pickup_bound_value(map_id: str) -> float:
    """An upper bound on V*_L if pickup and drop were allowed (see the module docstring)."""
    return solve(map_id, ball_shortcut_bound=True).expected_start_value()


def ball_free_finish_steps(spec: MapSpec) -> np.ndarray:
    """float (2, P): a pickup, the fewest moves to each door with every ball removed, and done.

    ``inf`` where no door is reachable. The least number of actions any plan that picks up a ball
    can take to finish from a pose (the module docstring says why).
    """
    grid = encode_map(spec, 0)
    ball_free = passable_of_encoding(grid) | (grid[..., 0] == BALL)
    steps = np.empty((2, spec.width * spec.height * 4))
    for goal_index, color in enumerate(GOAL_COLORS):
        moves = distances_to_goal(ball_free, spec.door(color)).reshape(-1).astype(float)
        steps[goal_index] = np.where(moves == UNREACHABLE, np.inf, moves + 2)
    return steps


def finish_value(done_action: np.ndarray, max_steps: int) -> np.ndarray:
    """What ``done`` next to the goal door pays as the k-th action (0 past the time limit)."""
    return np.where(done_action <= max_steps, 1.0 - 0.9 * np.minimum(done_action, max_steps) / max_steps, 0.0)


def _inside(spec: MapSpec, x: int, y: int) -> bool:
    return 0 <= x < spec.width and 0 <= y < spec.height
