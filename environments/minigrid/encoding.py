"""Minigrid's integer encoding of cells, restated so the vectorised path need not import minigrid.

The values equal ``minigrid.core.constants`` (a test checks it): a cell is (object id, colour id,
state); an empty cell is (1, 0, 0) and a cell the agent cannot see is (0, 0, 0). Door state 0 is
open, 1 closed.
"""

from __future__ import annotations

import numpy as np

from environments.minigrid.maps import GOAL_COLORS, MapSpec

UNSEEN, EMPTY, WALL, DOOR, BALL = 0, 1, 2, 4, 6
COLOR_TO_IDX = {"red": 0, "green": 1, "blue": 2, "purple": 3, "yellow": 4, "grey": 5}
GREY = COLOR_TO_IDX["grey"]  # the remembered colour before any ball has been seen
DOOR_OPEN, DOOR_CLOSED = 0, 1

NUM_ACTIONS = 7
VIEW_SIZE = 3  # agent_view_size; the agent sits at view (1, 2), facing up in the view
AGENT_VIEW_CELL = (1, 2)


def goal_color_id(goal_index: int) -> int:
    """Colour id of goal index 0 (red) or 1 (blue): 0 or 2."""
    return COLOR_TO_IDX[GOAL_COLORS[goal_index]]


def encode_map(spec: MapSpec, goal_index: int) -> np.ndarray:
    """The pristine grid of ``spec`` as Minigrid encodes it, uint8 (W, H, 3), balls in the goal colour."""
    grid = np.zeros((spec.width, spec.height, 3), dtype=np.uint8)
    grid[:, :] = (EMPTY, 0, 0)
    grid[[0, -1], :] = (WALL, GREY, 0)
    grid[:, [0, -1]] = (WALL, GREY, 0)
    for x, y, color in spec.walls:
        grid[x, y] = (WALL, COLOR_TO_IDX[color], 0)
    for x, y in spec.balls:
        grid[x, y] = (BALL, goal_color_id(goal_index), 0)
    for color in ("red", "blue"):
        x, y = spec.door(color)
        grid[x, y] = (DOOR, COLOR_TO_IDX[color], DOOR_CLOSED)
    return grid


def passable_of_encoding(grid: np.ndarray) -> np.ndarray:
    """Where forward may enter, from an encoded grid (..., 3): empty cells and open doors."""
    obj, state = grid[..., 0], grid[..., 2]
    return (obj == EMPTY) | ((obj == DOOR) & (state == DOOR_OPEN))
