"""What one `igx run` trains: one (algorithm, environment), or the paper's Figure-2 grid."""

from __future__ import annotations

from dataclasses import dataclass

from igx.errors import ConfigError

FIGURES = (2,)


@dataclass(frozen=True)
class Target:
    algo: str
    env: str
    family: str


def figure2_targets(algos: list[str], envs: list[str], minigrid: bool, vizdoom: bool) -> list[Target]:
    """Every Figure-2 environment x the 9 Figure-2 algorithms; --algo/--env (each repeatable) and a
    half narrow it."""
    import environments
    from igx.agents import spec
    from igx.report.grid import figure2_panels

    if minigrid and vizdoom:
        raise ConfigError("--minigrid and --vizdoom pick one half of the grid each; give at most one")
    families = {"minigrid"} if minigrid else {"vizdoom"} if vizdoom else {"minigrid", "vizdoom"}
    panels = [p.id for p in figure2_panels() if p.family in families]
    chosen_envs = [env for env, _ in resolved_environments(envs)] or panels
    for env in chosen_envs:
        if env not in panels:
            raise ConfigError(f"{env} is not a Figure-2 panel of this selection; valid: {', '.join(panels)}")
    grid_algos = spec.figure2_ids()
    chosen_algos = resolved_algorithms(algos) or grid_algos
    for algo in chosen_algos:
        if algo not in grid_algos:
            raise ConfigError(f"{algo} is not in Figure 2; valid: {', '.join(grid_algos)}")
    return [Target(a, e, environments.get_env_info(e).family) for e in chosen_envs for a in chosen_algos]


def targets_for(algos: list[str] | None, envs: list[str] | None, figure: int | None, minigrid: bool,
                vizdoom: bool) -> list[Target]:
    """What to train: every --algo x every --env (each repeatable), or the Figure-2 grid they narrow."""
    algos, envs = list(algos or []), list(envs or [])
    if figure is not None:
        if figure not in FIGURES:
            raise ConfigError(f"--figure {figure} is not a figure igx queues; valid: {', '.join(map(str, FIGURES))}")
        return figure2_targets(algos, envs, minigrid, vizdoom)
    if minigrid or vizdoom:
        raise ConfigError("--minigrid/--vizdoom narrow --figure 2; pass --figure 2 too")
    if not algos or not envs:
        raise ConfigError("give --algo and --env (see `igx algos`, `igx envs`), or --figure 2 for the paper's grid")
    return [Target(algo, env, family) for env, family in resolved_environments(envs)
            for algo in resolved_algorithms(algos)]


def resolved_algorithms(names: list[str]) -> list[str]:
    """Canonical ids in the order given, each once (an alias and its id are one algorithm)."""
    from igx.cli.choices import resolve_algorithm

    return list(dict.fromkeys(resolve_algorithm(name) for name in names))


def resolved_environments(names: list[str]) -> list[tuple[str, str]]:
    """(id, family) in the order given, each once (a gymnasium id and its igx id are one map)."""
    from igx.cli.choices import resolve_environment

    return list(dict.fromkeys(resolve_environment(name) for name in names))
