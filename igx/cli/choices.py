"""Turning what a user typed into canonical algorithm and environment ids, or a clear error; and
the shell-completion candidates for algorithm ids, environment ids, run ids and group hashes."""

from __future__ import annotations

import difflib

from igx.errors import ConfigError


def did_you_mean(typed: str, names) -> str:
    """' (did you mean 'ppo'?)' for the nearest of `names`, '' when none is close."""
    close = difflib.get_close_matches(typed.strip().lower(), list(names), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def resolve_algorithm(name: str) -> str:
    from igx.agents import spec

    table = spec.lookup_table()
    key = name.strip().lower()
    if key in table:
        return table[key].id
    raise ConfigError(f"unknown algorithm {name!r}{did_you_mean(key, table)}; valid: {', '.join(spec.algorithm_ids())}")


def resolve_environment(name: str) -> tuple[str, str]:
    """(canonical env id, family)."""
    import environments

    try:
        env_id = environments.resolve_env_id(name)
    except environments.UnknownEnvironment as exc:
        raise ConfigError(str(exc.args[0] if exc.args else exc)) from None
    return env_id, environments.get_env_info(env_id).family


def canonical_algo_filter(name: str | None) -> str | None:
    """Filters accept aliases too; an unknown name is an error, not an empty list."""
    return None if name is None else resolve_algorithm(name)


def canonical_env_filter(name: str | None) -> str | None:
    return None if name is None else resolve_environment(name)[0]


# Completion runs inside the shell's completion hook: it must answer fast, never print, never
# raise (a traceback would land in the person's prompt) and never create a registry.


def complete_algorithm(incomplete: str) -> list[tuple[str, str]]:
    """(id, paper name) of the algorithms whose id or alias starts with `incomplete`."""
    from igx.agents import spec

    typed = incomplete.strip().lower()
    found = {}
    for name, algorithm in spec.lookup_table().items():
        if name.startswith(typed):
            found.setdefault(algorithm.id if algorithm.id.startswith(typed) else name, algorithm.paper_name)
    return sorted(found.items())


def complete_environment(incomplete: str) -> list[tuple[str, str]]:
    """(id, paper name) of the environments whose igx id starts with `incomplete`."""
    import environments

    typed = incomplete.strip().lower()
    return [(info.id, info.paper_name) for info in environments.list_envs() if info.id.startswith(typed)]


def complete_run_id(incomplete: str) -> list[tuple[str, str]]:
    """(id, name) of the runs whose id starts with `incomplete`, most recent first."""
    return _from_registry(lambda registry: registry.id_candidates(incomplete))


def complete_group(incomplete: str) -> list[tuple[str, str]]:
    """(group hash, 'env algo') of the groups whose hash starts with `incomplete`."""
    return _from_registry(lambda registry: registry.group_candidates(incomplete.strip().lower()))


def _from_registry(ask) -> list[tuple[str, str]]:
    from igx.runs import paths

    try:
        if not paths.url_is_explicit() and not (paths.igx_home() / paths.REGISTRY_FILE).exists():
            return []  # no registry yet: nothing to offer, and completing must not create one
        from igx.runs.registry import Registry

        with Registry() as registry:
            return ask(registry)
    except Exception:  # an unusable registry offers nothing; the command itself will say why
        return []
