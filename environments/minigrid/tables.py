"""Per-map lookup tables that let the vectorised env step every env with array indexing.

A *cell* is numbered ``x * H + y`` (the C order of a (W, H) array, as ``passable[x, y]``); a *pose*
is ``cell * 4 + dir``, so an expert table of shape (W, H, 4) flattens to pose order.

Everything here is derived from the map data and Minigrid's rules, not from running Minigrid; the
replay test checks the result against the Farama env step by step.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from environments.minigrid.encoding import AGENT_VIEW_CELL, VIEW_SIZE, encode_map, passable_of_encoding
from environments.minigrid.expert import DIR_TO_VEC, LEFT, RIGHT, FORWARD, expert_action_table, goal_cells
from environments.minigrid.maps import GOAL_COLORS, MapSpec, get_map

AGENT_VIEW_INDEX = AGENT_VIEW_CELL[0] * VIEW_SIZE + AGENT_VIEW_CELL[1]  # 5: view (1, 2) flattened
STAY = 3  # column of ``next_pose`` for actions that do not move the agent


@dataclass(frozen=True)
class MapTables:
    spec: MapSpec
    num_cells: int
    num_poses: int
    next_pose: np.ndarray  # (P, 4) int64: pose after left, right, forward (if allowed), any other action
    front_cell: np.ndarray  # (P,) int64: the cell in front of the agent
    cell_of_pose: np.ndarray  # (P,) int64
    view_cells: np.ndarray  # (P, 9) int64: the cells of the 3x3 view, in [view_x][view_y] order
    templates: np.ndarray  # (2, C, 3) uint8: pristine encoded grid for goal index 0 (red) and 1 (blue)
    pristine_passable: np.ndarray  # (C,) bool
    goal_door_cell: np.ndarray  # (2,) int64: the goal door's cell per goal index
    at_goal: np.ndarray  # (2, C) bool: 4-adjacent to the goal door of each goal index
    pristine_expert: np.ndarray  # (2, P) int8: expert action on the pristine grid per goal index
    start_poses: np.ndarray  # (S,) int64: cell * 4 of every start cell (add the direction)


def pose_index(spec: MapSpec, x: int, y: int, d: int) -> int:
    return (x * spec.height + y) * 4 + d


def view_cell_coords(x: int, y: int, d: int) -> list[tuple[int, int]]:
    """World cells of the agent's 3x3 view, [view_x][view_y] order.

    The agent sits at view (1, 2) facing view-up; view x grows to the agent's right. With forward
    f = DIR_TO_VEC[d] and right r = (-f_y, f_x), view (i, j) is agent + (i - 1) * r + (2 - j) * f.
    """
    fx, fy = DIR_TO_VEC[d]
    rx, ry = -fy, fx
    return [(x + (i - 1) * rx + (2 - j) * fx, y + (i - 1) * ry + (2 - j) * fy)
            for i in range(VIEW_SIZE) for j in range(VIEW_SIZE)]


def visibility_table() -> np.ndarray:
    """(512, 9) bool: which view cells Minigrid shows, for every pattern of opaque view cells.

    Bit k of the pattern is view cell k ([view_x][view_y] order) being opaque (a wall or a closed
    door). This is ``minigrid.core.grid.Grid.process_vis`` evaluated on each pattern (a test checks
    it against Minigrid for all 512).
    """
    table = np.zeros((512, VIEW_SIZE * VIEW_SIZE), dtype=bool)
    for pattern in range(512):
        opaque = np.array([(pattern >> k) & 1 for k in range(9)], dtype=bool).reshape(VIEW_SIZE, VIEW_SIZE)
        table[pattern] = _process_vis(opaque).reshape(-1)
    return table


def _process_vis(opaque: np.ndarray) -> np.ndarray:
    # Minigrid's sweep: from the agent's row upwards, light spreads sideways and up from lit,
    # see-through cells.
    size = opaque.shape[0]
    mask = np.zeros_like(opaque)
    mask[AGENT_VIEW_CELL] = True
    for j in reversed(range(size)):
        for i in range(size - 1):
            if mask[i, j] and not opaque[i, j]:
                mask[i + 1, j] = True
                if j > 0:
                    mask[i + 1, j - 1] = mask[i, j - 1] = True
        for i in reversed(range(1, size)):
            if mask[i, j] and not opaque[i, j]:
                mask[i - 1, j] = True
                if j > 0:
                    mask[i - 1, j - 1] = mask[i, j - 1] = True
    return mask


@lru_cache(maxsize=None)
def map_tables(map_id: str) -> MapTables:
    spec = get_map(map_id)
    width, height = spec.width, spec.height
    num_cells = width * height
    num_poses = num_cells * 4
    templates = np.stack([encode_map(spec, g).reshape(num_cells, 3) for g in range(len(GOAL_COLORS))])
    passable = passable_of_encoding(templates[0])
    next_pose = np.zeros((num_poses, 4), dtype=np.int64)
    front_cell = np.zeros(num_poses, dtype=np.int64)
    view_cells = np.zeros((num_poses, VIEW_SIZE * VIEW_SIZE), dtype=np.int64)
    for x in range(width):
        for y in range(height):
            for d in range(4):
                p = pose_index(spec, x, y, d)
                dx, dy = DIR_TO_VEC[d]
                fx, fy = min(max(x + dx, 0), width - 1), min(max(y + dy, 0), height - 1)
                next_pose[p, LEFT] = pose_index(spec, x, y, (d - 1) % 4)
                next_pose[p, RIGHT] = pose_index(spec, x, y, (d + 1) % 4)
                next_pose[p, FORWARD] = pose_index(spec, fx, fy, d)
                next_pose[p, STAY] = p
                front_cell[p] = fx * height + fy
                # Border poses are never occupied; clamp their view so the table stays in range.
                view_cells[p] = [min(max(vx, 0), width - 1) * height + min(max(vy, 0), height - 1)
                                 for vx, vy in view_cell_coords(x, y, d)]
    passable_2d = passable.reshape(width, height)
    doors = [spec.door(color) for color in GOAL_COLORS]
    at_goal = np.zeros((len(GOAL_COLORS), num_cells), dtype=bool)
    for g, door in enumerate(doors):
        for cx, cy in goal_cells(door, width, height):
            at_goal[g, cx * height + cy] = True
    return MapTables(
        spec=spec,
        num_cells=num_cells,
        num_poses=num_poses,
        next_pose=next_pose,
        front_cell=front_cell,
        cell_of_pose=np.arange(num_poses, dtype=np.int64) // 4,
        view_cells=view_cells,
        templates=templates,
        pristine_passable=passable,
        goal_door_cell=np.array([dx * height + dy for dx, dy in doors], dtype=np.int64),
        at_goal=at_goal,
        pristine_expert=np.stack([expert_action_table(passable_2d, door).reshape(-1) for door in doors]),
        start_poses=np.array([(x * height + y) * 4 for x, y in spec.start_cells], dtype=np.int64),
    )


VISIBILITY = visibility_table()
