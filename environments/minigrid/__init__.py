"""The paper's eight Minigrid maps: map data, the gymnasium env, the BFS expert and a vectorised path.

Importing this package loads only the map data (standard library), so listing maps stays cheap. The
gymnasium env (``environments.minigrid.env``, which imports Farama minigrid and pygame) and the
vectorised env (``environments.minigrid.vector``, numpy only) are imported from their own modules.
"""

from environments.minigrid.maps import GOAL_COLORS, GYM_IDS, MAPS, MapSpec, get_map

__all__ = ["GOAL_COLORS", "GYM_IDS", "MAPS", "MapSpec", "get_map"]
