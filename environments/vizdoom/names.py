"""The Monster Rooms' names and action count: what code outside the engine needs to know of them.

Standard library only, so that the package (`environments.vizdoom`) and the engine's vector env
(`vector.py`) both import it without one importing the other.
"""

from __future__ import annotations

NUM_ACTIONS = 4  # forward, turn left, turn right, use

# igx id -> (paper name, gymnasium id, aliases: the original's ids)
NAMES: dict[str, tuple[str, str, tuple[str, ...]]] = {
    "monster_room_1": ("Monster Room 1", "igx/MonsterRoom1-v0",
                       ("ImpossiblyGoodVizDoomMonsterRoom1-v0", "ImpossiblyGoodVizDoomMonsterRoom-v0")),
    "monster_room_2": ("Monster Room 2", "igx/MonsterRoom2-v0",
                       ("ImpossiblyGoodVizDoomMonsterRoom2-v0", "ImpossiblyGoodVizDoomMonsterHall-v0")),
}

# Every gymnasium id and alias -> igx id: the gymnasium ids first, then the aliases.
GYM_IDS: dict[str, str] = {gym_id: env_id for env_id, (_, gym_id, _) in NAMES.items()} | {
    alias: env_id for env_id, (_, _, aliases) in NAMES.items() for alias in aliases}
# Every accepted spelling (igx id, gymnasium id, alias), lower-cased -> igx id.
_SPELLINGS: dict[str, str] = {name.lower(): env_id for name, env_id in GYM_IDS.items()} | {
    env_id: env_id for env_id in NAMES}


def resolve_vizdoom_id(name: str) -> str:
    """The igx id (``monster_room_1`` / ``monster_room_2``) of an igx id, gymnasium id or alias."""
    try:
        return _SPELLINGS[name.strip().lower()]
    except KeyError:
        raise KeyError(f"unknown ViZDoom environment {name!r}; valid: {', '.join(NAMES)}") from None
