"""The expert's exact expected return V_E on each map, by enumerating every initial state.

An episode starts from one of 2 (goal colour) x |start region| x 4 (direction) states, all equally
likely (``episode.draw_episode``). The expert is deterministic and never changes the grid (it uses
only left, right, forward and done), so each start has one return:
``1 - 0.9 * k / max_steps`` if its k-th action is ``done`` next to the goal door with k <= max_steps,
and 0 otherwise (truncated, or ``done`` elsewhere). V_E is their mean.

The agent-optimal value (full memory) is computed elsewhere; this module gives V_E only.
"""

from __future__ import annotations

import numpy as np

from environments.minigrid.encoding import encode_map, passable_of_encoding
from environments.minigrid.expert import DONE, bfs_expert_action, goal_cells, next_pose
from environments.minigrid.maps import GOAL_COLORS, MapSpec, get_map


def expert_return(map_id: str, goal_color: str, start: tuple[int, int], direction: int) -> float:
    """The return of the expert's episode from one initial state, stepping the expert's own labels."""
    spec = get_map(map_id)
    passable = _pristine_passable(spec)
    door = spec.door(goal_color)
    (x, y), d = start, direction
    for k in range(1, spec.max_steps + 1):
        action = bfs_expert_action(passable, (x, y, d), door)
        if action == DONE:
            return 1.0 - 0.9 * k / spec.max_steps if (x, y) in goal_cells(door, spec.width, spec.height) else 0.0
        x, y, d = next_pose(passable, (x, y, d), action)
    return 0.0  # truncated before saying done


def expert_value(map_id: str) -> float:
    """V_E: the mean expert return over every initial state (goal colour x start cell x direction)."""
    spec = get_map(map_id)
    returns = [expert_return(map_id, color, start, d)
               for color in GOAL_COLORS for start in spec.start_cells for d in range(4)]
    return float(np.mean(returns))


def _pristine_passable(spec: MapSpec) -> np.ndarray:
    return passable_of_encoding(encode_map(spec, 0))
