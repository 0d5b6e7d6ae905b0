"""Registers the Monster Rooms with gymnasium: ``igx/MonsterRoom1-v0``, ``igx/MonsterRoom2-v0`` and the
original's ids as aliases (``ImpossiblyGoodVizDoomMonsterRoom1-v0`` and ``...MonsterRoom-v0`` for room
1, ``ImpossiblyGoodVizDoomMonsterRoom2-v0`` and ``...MonsterHall-v0`` for room 2).

Registering imports neither vizdoom nor the env module; ``gymnasium.make`` does. No
``max_episode_steps`` is given: the env enforces its 72-step limit itself (as a truncation), and
gymnasium's ``TimeLimit`` would also flag ``truncated`` on a step that terminates.
"""

from __future__ import annotations

import gymnasium

from environments.vizdoom import GYM_IDS

ENTRY_POINT = "environments.vizdoom.env:MonsterRoomEnv"


def register() -> None:
    """Register every id once; ids already in gymnasium's registry are left as they are."""
    for gym_id, env_id in GYM_IDS.items():
        if gym_id in gymnasium.registry:
            continue
        gymnasium.register(id=gym_id, entry_point=ENTRY_POINT, kwargs={"env_id": env_id})
