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


def figure2_targets(algo: str | None, env: str | None, minigrid: bool, vizdoom: bool) -> list[Target]:
    """Every Figure-2 environment x the 9 Figure-2 algorithms; --algo/--env and a half narrow it."""
    import environments
    from igx.agents import spec
    from igx.cli.choices import resolve_algorithm, resolve_environment
    from igx.report.grid import figure2_panels

    if minigrid and vizdoom:
        raise ConfigError("--minigrid and --vizdoom pick one half of the grid each; give at most one")
    families = {"minigrid"} if minigrid else {"vizdoom"} if vizdoom else {"minigrid", "vizdoom"}
    envs = [p.id for p in figure2_panels() if p.family in families]
    if env is not None:
        chosen, _ = resolve_environment(env)
        if chosen not in envs:
            raise ConfigError(f"{chosen} is not a Figure-2 panel of this selection; valid: {', '.join(envs)}")
        envs = [chosen]
    algos = spec.figure2_ids()
    if algo is not None:
        chosen_algo = resolve_algorithm(algo)
        if chosen_algo not in algos:
            raise ConfigError(f"{chosen_algo} is not in Figure 2; valid: {', '.join(algos)}")
        algos = [chosen_algo]
    return [Target(a, e, environments.get_env_info(e).family) for e in envs for a in algos]


def targets_for(algo: str | None, env: str | None, figure: int | None, minigrid: bool, vizdoom: bool) -> list[Target]:
    from igx.cli.choices import resolve_algorithm, resolve_environment

    if figure is not None:
        if figure not in FIGURES:
            raise ConfigError(f"--figure {figure} is not a figure igx queues; valid: {', '.join(map(str, FIGURES))}")
        return figure2_targets(algo, env, minigrid, vizdoom)
    if minigrid or vizdoom:
        raise ConfigError("--minigrid/--vizdoom narrow --figure 2; pass --figure 2 too")
    if algo is None or env is None:
        raise ConfigError("give --algo and --env (see `igx algos`, `igx envs`), or --figure 2 for the paper's grid")
    env_id, family = resolve_environment(env)
    return [Target(resolve_algorithm(algo), env_id, family)]
