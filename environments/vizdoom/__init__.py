"""The paper's two ViZDoom environments, Monster Room 1 and 2, with maps generated from code.

Importing this package loads only map data (standard library): ``vizdoom`` is imported when an
engine is built (``environments.vizdoom.game``), so listing environments stays fast and works without
vizdoom installed. Modules:

* ``names``: ids, gymnasium ids and aliases, the action count (standard library only);
* ``geometry``, ``layouts``: the maps as geometry (sectors, doors, windows, exits, poses, waypoints);
* ``udmf``, ``wad``: the UDMF map text and the cached PWAD ViZDoom loads;
* ``game``: one configured engine; ``episode``, ``rules``, ``expert``, ``frames``: the task;
* ``env`` (gymnasium ``MonsterRoomEnv``), ``vector`` (``VizdoomVecEnv``), ``registration``;
* ``render`` (map and first-person pictures), ``bench`` (``python -m environments.vizdoom.bench``).
"""

from __future__ import annotations

from typing import Sequence

from environments.base import EnvInfo, Seed
from environments.vizdoom.layouts import LAYOUTS
from environments.vizdoom.names import GYM_IDS, NAMES, NUM_ACTIONS, resolve_vizdoom_id
from environments.vizdoom.rules import MAX_STEPS


def _size(layout_id: str) -> str:
    """The map's bounding box in map units, e.g. ``"448x288 units"``."""
    points = [p for sector in LAYOUTS[layout_id].sectors for p in sector.outline]
    xs, ys = [p[0] for p in points], [p[1] for p in points]
    return f"{max(xs) - min(xs):g}x{max(ys) - min(ys):g} units"


# The waypoint expert exited in 200 of 200 episodes on each map (100 per monster side, seeds 0..99,
# tests/environments/test_vizdoom_expert.py re-measures it); 95% Wilson interval for 200/200.
EXPERT_SUCCESS_RATE, EXPERT_SUCCESS_INTERVAL = 1.0, (0.981, 1.0)

VIZDOOM_ENVS: tuple[EnvInfo, ...] = tuple(
    EnvInfo(id=env_id, paper_name=paper_name, gym_id=gym_id, family="vizdoom", max_steps=MAX_STEPS,
            size=_size(env_id), num_actions=NUM_ACTIONS, v_expert=None, v_agent_optimal=None, aliases=aliases,
            expert_success_rate=EXPERT_SUCCESS_RATE, expert_success_interval=EXPERT_SUCCESS_INTERVAL)
    for env_id, (paper_name, gym_id, aliases) in NAMES.items()
)


def make_vec(env_id: str, seeds: Sequence[Seed], engine_core: int | None = None):
    """``VizdoomVecEnv(env_id, seeds)``: N engines in this process (imports vizdoom)."""
    from environments.vizdoom.vector import VizdoomVecEnv

    return VizdoomVecEnv(env_id, seeds, engine_core=engine_core)


__all__ = ["GYM_IDS", "NUM_ACTIONS", "VIZDOOM_ENVS", "make_vec", "resolve_vizdoom_id"]
