"""Registers every Minigrid map with gymnasium: ``igx/<Name>-v0`` plus the original's ids as aliases.

Aliases are the paper-era ids (``ImpossiblyGood-ExampleFour-9x9-v0``, ...) and the original README's
ids (``ImpossiblyGood-LateExplore-v0``, ...). Departure: ``ImpossiblyGood-Backtrack1-v0``, whose
original entry point was broken, works here. No ``max_episode_steps`` is given: the env enforces
its own time limit as a truncation, and gymnasium's ``TimeLimit`` would also flag ``truncated`` on a
step that terminates.
"""

from __future__ import annotations

import gymnasium

from environments.minigrid.maps import GYM_IDS

ENTRY_POINT = "environments.minigrid.env:ImpossiblyGoodEnv"


def register() -> None:
    """Register every id once; ids already in gymnasium's registry are left as they are."""
    for gym_id, map_id in GYM_IDS.items():
        if gym_id in gymnasium.registry:
            continue
        gymnasium.register(id=gym_id, entry_point=ENTRY_POINT, kwargs={"map_id": map_id})
