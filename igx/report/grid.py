"""Figure 2 as data: which environments and algorithms it shows, in which order and colours.

The algorithm list lives here and not in `igx.agents.spec` because `igx.report` must never import
`igx.agents` (architecture.md): figures, tables and claims need no torch. Colours are those of the
original `plot_results.py` (original-implementation.md §4); names are the paper's.

Environments come from `environments.catalog` where it knows them; the two ViZDoom rooms are listed
here too, so that their panels exist (saying "no runs") before the rooms are built.
"""

from __future__ import annotations

from dataclasses import dataclass

import environments

MINIGRID, GRAPH, VIZDOOM = "minigrid", "graph", "vizdoom"
FALLBACK_COLORS = ("saddlebrown", "hotpink", "olive", "cyan", "navy", "lime")


@dataclass(frozen=True)
class AlgorithmStyle:
    id: str
    paper_name: str
    color: str
    in_grid: bool  # one of the nine algorithms of Figure 2 (and so of the claims)


FIGURE2_ALGORITHMS: tuple[AlgorithmStyle, ...] = (
    AlgorithmStyle("ppo", "PPO", "red", True),
    AlgorithmStyle("teacher_distill", "Teacher Distill", "darkturquoise", True),
    AlgorithmStyle("on_policy_distill", "On-Policy Distill", "blue", True),
    AlgorithmStyle("on_policy_distill_r", "On-Policy Distill+R", "magenta", True),
    AlgorithmStyle("n_distill_r", "N-Distill+R", "dimgrey", True),
    AlgorithmStyle("expert_matching_r", "Expert Matching Reward+R", "black", True),
    AlgorithmStyle("advisor", "ADVISOR", "gold", True),
    AlgorithmStyle("elf", "ELF", "green", True),
    AlgorithmStyle("teacher_distill_ppo", "Teacher Distill then PPO", "darkorchid", True),
)
# Drawn when present, never part of the grid's gaps or of a claim (decisions.md).
EXTRA_ALGORITHMS: tuple[AlgorithmStyle, ...] = (
    AlgorithmStyle("cosil", "COSIL (extra, not in Table 1)", "orange", False),
)
_STYLES = {style.id: style for style in (*FIGURE2_ALGORITHMS, *EXTRA_ALGORITHMS)}

# The paper's protocol per family: (frames per run, seeds). Graph examples have none (Section 4 is exact).
PAPER_PROTOCOL: dict[str, tuple[int, int]] = {MINIGRID: (2**20, 10), VIZDOOM: (2**21, 3)}

# Rooms not (yet) in the catalog still get their Figure-2 panels.
VIZDOOM_ROOMS: tuple[tuple[str, str], ...] = (
    ("monster_room_1", "Monster Room 1"),
    ("monster_room_2", "Monster Room 2"),
)


@dataclass(frozen=True)
class EnvPanel:
    id: str
    paper_name: str
    family: str
    available: bool  # known to `environments` (so `igx run` can train on it)


@dataclass(frozen=True)
class Reference:
    """A horizontal reference line of a panel (and, for a measured one, its interval)."""

    label: str
    value: float
    linestyle: str
    low: float | None = None
    high: float | None = None


def grid_algorithm_ids() -> list[str]:
    return [style.id for style in FIGURE2_ALGORITHMS]


def algorithm_style(algo: str) -> AlgorithmStyle:
    """The style of `algo`; an algorithm this table does not know yet still gets a stable colour."""
    if algo in _STYLES:
        return _STYLES[algo]
    color = FALLBACK_COLORS[sum(map(ord, algo)) % len(FALLBACK_COLORS)]
    return AlgorithmStyle(algo, algo, color, False)


def algorithm_order(algo: str) -> tuple[int, str]:
    """Sort key: the grid's order, then the extras, then anything else by name."""
    order = list(_STYLES)
    return (order.index(algo), "") if algo in _STYLES else (len(order), algo)


def _catalog_info(env: str):
    try:
        return environments.get_env_info(env)
    except environments.UnknownEnvironment:
        return None


def env_panel(env: str) -> EnvPanel:
    info = _catalog_info(env)
    if info is not None:
        return EnvPanel(info.id, info.paper_name, info.family, True)
    names = dict(VIZDOOM_ROOMS)
    if env in names:
        return EnvPanel(env, names[env], VIZDOOM, False)
    return EnvPanel(env, env, "unknown", False)


def figure2_panels() -> list[EnvPanel]:
    """The ten panels of Figure 2: the eight Minigrid maps in the paper's order, then ViZDoom."""
    minigrid = [env_panel(info.id) for info in environments.list_envs() if info.family == MINIGRID]
    return minigrid + [env_panel(room) for room, _ in VIZDOOM_ROOMS]


def env_order(env: str) -> tuple[int, str]:
    """Sort key: Figure 2's panels, then the rest of the catalog (graph examples), then by name."""
    order = [panel.id for panel in figure2_panels()]
    order += [info.id for info in environments.list_envs() if info.id not in order]
    return (order.index(env), "") if env in order else (len(order), env)


def env_family(env: str) -> str:
    return env_panel(env).family


def uses_success_rate(env: str) -> bool:
    """ViZDoom scores runs by success rate (fraction of episodes exiting), the others by return."""
    return env_family(env) == VIZDOOM


def agent_optimal_value(env: str) -> float | None:
    """V*_L: exact on the graph examples, the agent-optimal upper bound (full memory) on Minigrid."""
    info = _catalog_info(env)
    return None if info is None else info.v_agent_optimal


def expert_value(env: str) -> float | None:
    info = _catalog_info(env)
    return None if info is None else info.v_expert


def reference_lines(env: str) -> list[Reference]:
    """V_E and V*_L where exact; on ViZDoom the expert's measured success rate, where measured."""
    if uses_success_rate(env):
        info = _catalog_info(env)
        # a ViZDoom catalog entry may carry the expert's Monte-Carlo success rate and its interval
        measured = getattr(info, "expert_success_rate", None) if info is not None else None
        if measured is None:
            return []
        low, high = getattr(info, "expert_success_interval", None) or (None, None)
        return [Reference("expert success rate (measured)", float(measured), "--", low, high)]
    lines = []
    if expert_value(env) is not None:
        lines.append(Reference("expert V_E (exact)", float(expert_value(env)), "--"))
    if agent_optimal_value(env) is not None:
        label = "agent-optimal upper bound V*_L (full memory)"
        lines.append(Reference(label, float(agent_optimal_value(env)), ":"))
    return lines


def normalised_score_kind(env: str) -> str | None:
    """How a run's final score is normalised across environments: 'success', 'return / V*_L', or
    None where no normaliser exists."""
    if uses_success_rate(env):
        return "success"
    return "return / V*_L" if agent_optimal_value(env) else None


def paper_protocol(env: str) -> tuple[int, int] | None:
    """(frames, seeds) the paper ran on `env`'s family, None where it ran none."""
    return PAPER_PROTOCOL.get(env_family(env))
