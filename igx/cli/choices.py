"""Turning what a user typed into canonical algorithm and environment ids, or a clear error."""

from __future__ import annotations

import difflib

from igx.errors import ConfigError


def resolve_algorithm(name: str) -> str:
    from igx.agents import spec

    table = spec.lookup_table()
    key = name.strip().lower()
    if key in table:
        return table[key].id
    close = difflib.get_close_matches(key, list(table), n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise ConfigError(f"unknown algorithm {name!r}{hint}; valid: {', '.join(spec.algorithm_ids())}")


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
