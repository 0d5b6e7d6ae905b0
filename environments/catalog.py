"""Every igx environment by name: what ``igx envs`` lists, name resolution, and ``make_vec``.

Listing is instant: the exact reference values are stored below as constants (computed by
``environments.exact``; ``tests/environments/test_catalog.py`` recomputes each one and fails if a
constant drifts by more than 1e-6), and no environment is built until ``make_vec`` is called.
The ViZDoom rooms (``environments.vizdoom``) are listed with the expert's measured success rate
instead of exact values.
"""

from __future__ import annotations

import difflib
from typing import Sequence

from environments.base import EnvInfo, Seed, VecEnv
from environments.graph.examples import EXAMPLES, MAX_STEPS as GRAPH_MAX_STEPS, NUM_ACTIONS as GRAPH_NUM_ACTIONS
from environments.minigrid.maps import MAPS
from environments.vizdoom import VIZDOOM_ENVS

MINIGRID_NUM_ACTIONS = 7
SUGGESTION_CUTOFF = 0.5  # difflib similarity below which a suggestion would only mislead

# (V_E, V*_L) by igx id, from environments.exact (Minigrid's V*_L: agent-optimal upper bound, full
# memory). Minigrid values are 1 - 0.9 * (mean finishing step) / max_steps, hence the long decimals.
EXACT_VALUES: dict[str, tuple[float, float]] = {
    "single_branch": (0.9265306122, 0.9265306122),
    "backtrack_1": (0.9265306122, 0.8852040816),
    "backtrack_2": (0.9388888889, 0.9027777778),
    "early_explore_1": (0.9632653061, 0.9311224490),
    "early_explore_2": (0.9500000000, 0.9250000000),
    "early_explore_3": (0.9500000000, 0.9138888889),
    "late_explore": (0.9500000000, 0.9083333333),
    "open": (0.9564814815, 0.9250771605),
    "example_1": (0.98, 0.98),
    "example_2": (0.98, 0.97),
    "example_3": (0.99, 0.97),
    "example_4": (0.98, 0.96),
}


class UnknownEnvironment(KeyError):
    """A name that is no igx id, gymnasium id or alias. The message names it and the valid ids."""

    def __init__(self, name: str, valid_ids: Sequence[str], nearest: str | None):
        self.name, self.valid_ids, self.nearest = name, tuple(valid_ids), nearest
        suggestion = f" did you mean {nearest!r}?" if nearest else ""
        super().__init__(f"unknown environment {name!r};{suggestion} valid ids: {', '.join(valid_ids)}")

    def __str__(self) -> str:  # KeyError would print the message in quotes
        return self.args[0]


def _minigrid_info(map_id: str) -> EnvInfo:
    spec = MAPS[map_id]
    v_expert, v_agent_optimal = EXACT_VALUES[map_id]
    return EnvInfo(
        id=spec.id,
        paper_name=spec.paper_name,
        gym_id=spec.gym_id,
        family="minigrid",
        max_steps=spec.max_steps,
        size=spec.size,
        num_actions=MINIGRID_NUM_ACTIONS,
        v_expert=v_expert,
        v_agent_optimal=v_agent_optimal,
        aliases=spec.aliases,
    )


def _graph_info(example_id: str) -> EnvInfo:
    example = EXAMPLES[example_id]
    v_expert, v_agent_optimal = EXACT_VALUES[example_id]
    return EnvInfo(
        id=example.id,
        paper_name=example.paper_name,
        gym_id=example.gym_id,
        family="graph",
        max_steps=GRAPH_MAX_STEPS,
        size=example.size,
        num_actions=GRAPH_NUM_ACTIONS,
        v_expert=v_expert,
        v_agent_optimal=v_agent_optimal,
    )


_INFOS: dict[str, EnvInfo] = {
    info.id: info for info in [*map(_minigrid_info, MAPS), *map(_graph_info, EXAMPLES), *VIZDOOM_ENVS]
}

# Every accepted spelling, lower-cased -> igx id. igx ids are case-insensitive by design; gymnasium
# ids are matched case-insensitively too (no two names collide, which a test checks).
_NAMES: dict[str, str] = {
    name.lower(): info.id for info in _INFOS.values() for name in (info.id, info.gym_id, *info.aliases)
}


def list_envs() -> list[EnvInfo]:
    """Every environment: the 8 Minigrid maps in the paper's order, graph Examples I-IV, the 2 ViZDoom rooms."""
    return list(_INFOS.values())


def resolve_env_id(name: str) -> str:
    """The igx id of an igx id, gymnasium id or alias; ``UnknownEnvironment`` otherwise."""
    try:
        return _NAMES[name.strip().lower()]
    except KeyError:
        # The nearest accepted spelling, unless nothing is even roughly alike ("xyz" suggests nothing).
        nearest = difflib.get_close_matches(name.strip().lower(), _NAMES, n=1, cutoff=SUGGESTION_CUTOFF)
        raise UnknownEnvironment(name, list(_INFOS), _NAMES[nearest[0]] if nearest else None) from None


def get_env_info(name: str) -> EnvInfo:
    return _INFOS[resolve_env_id(name)]


def make_vec(name: str, seeds: Sequence[Seed]) -> VecEnv:
    """N environments stepped together, env i seeded from ``seeds[i]`` (see ``environments.base``)."""
    info = get_env_info(name)
    return _VEC_FACTORIES[info.family](info.id, seeds)


def _minigrid_vec(env_id: str, seeds: Sequence[Seed]) -> VecEnv:
    from environments.minigrid.vector import MinigridVecEnv

    return MinigridVecEnv(env_id, seeds)


def _graph_vec(env_id: str, seeds: Sequence[Seed]) -> VecEnv:
    from environments.graph.vector import GraphVecEnv

    return GraphVecEnv(env_id, seeds)


def _vizdoom_vec(env_id: str, seeds: Sequence[Seed]) -> VecEnv:
    from environments.vizdoom import make_vec as make_vizdoom_vec  # imports vizdoom only now

    return make_vizdoom_vec(env_id, seeds)


_VEC_FACTORIES = {"minigrid": _minigrid_vec, "graph": _graph_vec, "vizdoom": _vizdoom_vec}
