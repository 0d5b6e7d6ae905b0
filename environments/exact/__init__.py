"""Exact reference values of every environment with a finite model: V_E and V*_L.

``expert_value(env_id)`` is the expert's expected return; ``agent_optimal_value(env_id)`` the best
expected return of an agent without the expert's privileged information (exact on the graph
examples; on Minigrid an upper bound with full memory, see ``environments.exact.minigrid``). Both
run a dynamic program or an enumeration, milliseconds to a second; ``environments.catalog`` stores
their results as constants so that listing environments computes nothing.
"""

from __future__ import annotations

from environments.exact import graph
from environments.graph.examples import EXAMPLES
from environments.minigrid.maps import MAPS


def expert_value(env_id: str) -> float:
    """V_E of an igx id (``"late_explore"``, ``"example_2"``)."""
    return _family_module(env_id).expert_value(env_id)


def agent_optimal_value(env_id: str) -> float:
    """V*_L of an igx id."""
    return _family_module(env_id).agent_optimal_value(env_id)


def _family_module(env_id: str):
    if env_id in EXAMPLES:
        return graph
    if env_id in MAPS:
        # Imported on use: the Minigrid solver loads the Farama env to read its visibility.
        from environments.exact import minigrid

        return minigrid
    raise KeyError(f"no exact model for {env_id!r}; known: {', '.join([*MAPS, *EXAMPLES])}")


__all__ = ["agent_optimal_value", "expert_value"]
