"""Figure 2 as data: which environments and algorithms it shows, in which order and colours.

The algorithms, their order and their paper names come from `igx.algorithms`, the table
`igx.agents.spec` reads too (the report imports no `igx.agents`, docs/design.md "Dependency
rules"); what this module adds is each one's colour, line style and marker.

Styles depart from the original `plot_results.py` (docs/reference.md "The original protocol";
docs/decisions.md "Figure 2's colours and styles"), whose colours
keep their hue family here (red -> vermillion, blue -> blue, turquoise -> sky blue, magenta ->
reddish purple, gold -> orange, green -> bluish green) but come from the colour-blind-safe
Okabe-Ito palette, with three of Paul Tol's where it has too few: the original's red PPO and
green ELF (the comparison the paper is about) look alike to red-green colour-blind readers, its
blue On-Policy Distill and dark-orchid Teacher Distill then PPO look alike to everyone, its
dim-grey N-Distill+R and black Expert Matching+R are one colour in greyscale, and its gold is
faint on white. Every algorithm also has its own marker and a line style, chosen so that two
algorithms whose greyscale luminance is within 0.08 never share a line style: the figure reads
in greyscale and without colour (a test holds the table to it).

Environments come from `environments.catalog` where it knows them; the two ViZDoom rooms are listed
here too, so that their panels exist (saying "no runs") before the rooms are built.
"""

from __future__ import annotations

from dataclasses import dataclass

import environments
from igx.algorithms import ALGORITHM_NAMES, AlgorithmName, figure2_ids

MINIGRID, GRAPH, VIZDOOM = "minigrid", "graph", "vizdoom"
FALLBACK_COLORS = ("saddlebrown", "hotpink", "olive", "cyan", "navy", "lime")
FALLBACK_MARKERS = ("1", "2", "3", "4", "+", "x")  # unfilled: never one of the table's filled markers


@dataclass(frozen=True)
class AlgorithmStyle:
    id: str
    paper_name: str
    color: str
    in_grid: bool  # one of the nine algorithms of Figure 2 (and so of the claims)
    linestyle: str = "-"  # of its first configuration group (further groups get other styles)
    marker: str = "o"  # on every group's curve, so groups of one algorithm share it


# (colour, line style of the first configuration group, marker) per algorithm. Greyscale luminance
# (0.299 R + 0.587 G + 0.114 B) in the comments: neighbours within 0.08 differ in line style.
LOOKS: dict[str, tuple[str, str, str]] = {
    "ppo": ("#D55E00", "--", "o"),  # vermillion, 0.47
    "teacher_distill": ("#56B4E9", "--", "s"),  # sky blue, 0.62
    "on_policy_distill": ("#0072B2", ":", "^"),  # blue, 0.34
    "on_policy_distill_r": ("#CC79A7", "-.", "v"),  # reddish purple, 0.59
    "n_distill_r": ("#882255", "-.", "D"),  # Tol's wine, 0.28
    "expert_matching_r": ("#000000", "-", "X"),  # black, 0
    "advisor": ("#E69F00", ":", "P"),  # orange, 0.64
    "elf": ("#009E73", "-", "*"),  # bluish green, 0.42
    "teacher_distill_ppo": ("#332288", "--", "p"),  # Tol's indigo, 0.20
    "cosil": ("#999933", "-", "h"),  # Tol's olive, 0.55
    "n_distill_r_env_mean": ("#AA4499", "-.", "d"),  # Tol's purple, 0.42 (N-Distill+R's line style)
}


def _named_style(name: AlgorithmName) -> AlgorithmStyle:
    fallback = _fallback_style(name.id)  # a new algorithm without a look yet is still drawn
    color, linestyle, marker = LOOKS.get(name.id, (fallback.color, fallback.linestyle, fallback.marker))
    return AlgorithmStyle(name.id, name.paper_name, color, name.in_figure2, linestyle, marker)


def _fallback_style(algo: str) -> AlgorithmStyle:
    """A stable colour and marker from the name alone, never one of the table's."""
    index = sum(map(ord, algo))
    color = FALLBACK_COLORS[index % len(FALLBACK_COLORS)]
    return AlgorithmStyle(algo, algo, color, False, "-", FALLBACK_MARKERS[index % len(FALLBACK_MARKERS)])


FIGURE2_ALGORITHMS: tuple[AlgorithmStyle, ...] = tuple(_named_style(n) for n in ALGORITHM_NAMES if n.in_figure2)
# Drawn when present, never part of the grid's gaps or of a claim (docs/decisions.md "COSIL is an
# extra outside Figure 2").
EXTRA_ALGORITHMS: tuple[AlgorithmStyle, ...] = tuple(_named_style(n) for n in ALGORITHM_NAMES if not n.in_figure2)
_STYLES = {style.id: style for style in (*FIGURE2_ALGORITHMS, *EXTRA_ALGORITHMS)}

# The paper's protocol per family: (frames per run, seeds). It gives none for the Section 4 (graph)
# examples, whose values are exact: 3 seeds x 2^17 frames is taken as theirs.
PAPER_PROTOCOL: dict[str, tuple[int, int]] = {MINIGRID: (2**20, 10), VIZDOOM: (2**21, 3), GRAPH: (2**17, 3)}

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
    return figure2_ids()


def algorithm_style(algo: str) -> AlgorithmStyle:
    """The style of `algo`; an algorithm this table does not know yet still gets a stable colour."""
    return _STYLES.get(algo) or _fallback_style(algo)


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
    """V_E and V*_L where exact; on ViZDoom the expert's measured success rate, where measured.
    Labels are mathtext (figure legends render `$V^*_L$` as math)."""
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
        lines.append(Reference("expert $V_E$ (exact)", float(expert_value(env)), "--"))
    if agent_optimal_value(env) is not None:
        label = "agent-optimal upper bound $V^*_L$ (full memory)"
        lines.append(Reference(label, float(agent_optimal_value(env)), ":"))
    return lines


def normalised_score_kind(env: str) -> str | None:
    """How a run's final score is normalised across environments: 'success', 'return / V*_L', or
    None where no normaliser exists."""
    if uses_success_rate(env):
        return "success"
    return "return / V*_L" if agent_optimal_value(env) else None


def paper_protocol(env: str) -> tuple[int, int] | None:
    """(frames, seeds) the paper ran on `env`'s family (taken for the graph examples), None for
    a family it does not know."""
    return PAPER_PROTOCOL.get(env_family(env))
