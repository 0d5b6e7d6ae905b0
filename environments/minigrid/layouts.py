"""Expert tables per grid layout, for the vectorised env.

The expert's answer depends on the pose, the goal door and which cells are passable. Each env of a
``MinigridVecEnv`` points at one row of a ``LayoutBank``: the expert's action for every pose of its
current layout. Rows 0 and 1 are the pristine map with a red and a blue goal; a pickup, a drop or an
opened door moves the env to the row of its new layout, computed once per distinct layout (a map
has few: two balls, each carried or lying somewhere) and then reused.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from environments.minigrid.expert import expert_action_table
from environments.minigrid.tables import MapTables, map_tables


@lru_cache(maxsize=16384)
def _layout_actions(map_id: str, goal_index: int, passable_bytes: bytes) -> np.ndarray:
    tables = map_tables(map_id)
    spec = tables.spec
    passable = np.frombuffer(passable_bytes, dtype=bool).reshape(spec.width, spec.height)
    table = expert_action_table(passable, spec.door(("red", "blue")[goal_index])).reshape(-1)
    table.flags.writeable = False
    return table


class LayoutBank:
    """Rows of expert actions, (L, P) int8, one per (goal, passable layout) met so far."""

    def __init__(self, tables: MapTables):
        self.tables = tables
        self._rows: dict[tuple[int, bytes], int] = {}
        self.actions = np.zeros((16, tables.num_poses), dtype=np.int8)
        self._size = 0
        for goal_index in range(2):
            self.row_for(goal_index, tables.pristine_passable)

    def row_for(self, goal_index: int, passable: np.ndarray) -> int:
        """The row of this layout, added on first sight."""
        key = (int(goal_index), np.ascontiguousarray(passable, dtype=bool).tobytes())
        row = self._rows.get(key)
        if row is None:
            row = self._add(_layout_actions(self.tables.spec.id, *key))
            self._rows[key] = row
        return row

    def _add(self, actions: np.ndarray) -> int:
        if self._size == len(self.actions):
            grown = np.zeros((2 * len(self.actions), self.tables.num_poses), dtype=np.int8)
            grown[: self._size] = self.actions
            self.actions = grown
        self.actions[self._size] = actions
        self._size += 1
        return self._size - 1
