"""Sweep files: `igx run --config sweep.toml`, and `igx show ID --toml`, which writes one run's
resolved configuration in the same format (copy a run into a sweep file).

    algorithms = ["ppo", "elf"]         # a name or a list of names (`igx algos`)
    environments = ["late_explore"]     # a name or a list of names (`igx envs`)
    seeds = 10                          # as --seeds: a count (0..9) or "3..9"; or seed = 7
    frames = 65536                      # as --frames; eval_every, eval_episodes, precision alike
    [set]                               # as --set: any configuration key
    lr = [1e-3, 5e-4]                   # a list is a grid: one group per value

Every combination (algorithm x environment x each value of every list) is one group, exactly as
the `igx run` command with the same options makes it: same resolved configuration, same hash.
"""

from __future__ import annotations

import difflib
import itertools
import json
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

from igx.cli.seeds import Seeds, parse_seeds
from igx.cli.sweep import Target
from igx.errors import ConfigError

KEY_OPTIONS = ("frames", "eval_every", "eval_episodes", "precision")  # what the options of the same names set
TOP_KEYS = ("algorithms", "environments", "seeds", "seed", *KEY_OPTIONS, "set")
SCALARS = (str, int, float, bool)


@dataclass(frozen=True)
class SweepPoint:
    """One group to queue: what `igx run --algo A --env E [--frames F ...] [--set k=v ...]` asks for."""

    target: Target
    overrides: dict


@dataclass(frozen=True)
class Sweep:
    points: list[SweepPoint]
    seeds: Seeds


def read_sweep(path: Path) -> Sweep:
    """The sweep a file describes; ConfigError (one line, naming the key and what is valid) for
    a file that cannot be read or parsed, an unknown key or a value of the wrong kind."""
    from igx.cli.choices import resolve_algorithm, resolve_environment

    name = str(path)
    data = load(path)
    check_keys(data, name)
    algos = list(dict.fromkeys(resolve_algorithm(a) for a in names(data, "algorithms", name)))
    envs = list(dict.fromkeys(resolve_environment(e) for e in names(data, "environments", name)))
    seed = data.get("seed")
    if seed is not None and not is_int(seed):
        raise ConfigError(f"seed in {name} must be an integer, got {seed!r}")
    seeds = parse_seeds(data.get("seeds"), seed, seeds_name="seeds", seed_name="seed", where=f" in {name}")
    grid = config_grid(data, name)
    points = [SweepPoint(Target(algo, env_id, family), dict(zip(grid, values)))
              for env_id, family in envs for algo in algos for values in itertools.product(*grid.values())]
    if any(point.overrides.get("precision") == "bf16" for point in points):
        from igx.cli.run_options import warn_without_bf16_units

        warn_without_bf16_units()
    return Sweep(points, seeds)


def load(path: Path) -> dict:
    try:
        with open(path, "rb") as handle:
            return tomllib.load(handle)
    except FileNotFoundError:
        raise ConfigError(f"--config {path}: no such file") from None
    except OSError as exc:
        raise ConfigError(f"--config {path} cannot be read: {exc.strerror or exc}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"--config {path} is not valid TOML: {exc}") from None


def check_keys(data: dict, name: str) -> None:
    for key in data:
        if key in TOP_KEYS:
            continue
        close = difflib.get_close_matches(key, TOP_KEYS, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ConfigError(f"unknown key {key!r} in {name}{hint}; valid keys: {', '.join(TOP_KEYS)}"
                          " (configuration keys such as lr go in its [set] table)")
    for key, listing in (("algorithms", "igx algos"), ("environments", "igx envs")):
        if key not in data:
            raise ConfigError(f"{name} names no {key}: add {key} = [...] (see `{listing}`)")
    if "set" in data and not isinstance(data["set"], dict):
        raise ConfigError(f"set in {name} must be a table ([set] followed by key = value lines), got {data['set']!r}")


def names(data: dict, key: str, name: str) -> list[str]:
    value = data[key]
    values = value if isinstance(value, list) else [value]
    if not values or not all(isinstance(v, str) for v in values):
        raise ConfigError(f"{key} in {name} must be a name or a non-empty list of names, got {value!r}")
    return values


def config_grid(data: dict, name: str) -> dict[str, list]:
    """Configuration key -> its values (one, or a grid's list), from the keys that mirror the
    options and from [set]; a key in both places is refused, as `--set frames=` with `--frames` is."""
    table = data.get("set", {})
    grid: dict[str, list] = {}
    for key in KEY_OPTIONS:
        if key in data:
            if key in table:
                raise ConfigError(f"{key} is set twice in {name} ({key} = ... and set.{key} = ...): give one of them")
            grid[key] = values_of(key, data[key], name)
    for key, value in table.items():
        grid[key] = values_of(f"set.{key}", value, name)
    return {key.removeprefix("set."): values for key, values in grid.items()}


def values_of(key: str, value, name: str) -> list:
    values = value if isinstance(value, list) else [value]
    if not values:
        raise ConfigError(f"{key} in {name} is an empty list: a grid needs at least one value")
    for item in values:
        if not isinstance(item, SCALARS):
            raise ConfigError(f"{key} in {name} must be a number, a string or a boolean, or a list of them"
                              f" (a grid), got {item!r}")
    return values


def is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


# -- writing: one run's resolved configuration as a sweep file ------------------------------------

BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def run_as_toml(run) -> str:
    """The sweep file that queues `run`'s group and seed again: every key of its resolved
    configuration pinned, so changed defaults do not change what it trains."""
    config = dict(run.config)
    lines = [f"# {comment_text(run.name)} (run {comment_text(run.id)}, group {comment_text(run.group)}):"
             " `igx run --config FILE` queues this configuration",
             f"algorithms = [{toml_value(config.pop('algo', run.algo))}]",
             f"environments = [{toml_value(config.pop('env', run.env))}]",
             f"seed = {int(config.pop('seed', run.seed))}"]
    for key in KEY_OPTIONS:
        if key in config:
            lines.append(entry(key, config.pop(key)))
    lines += ["", "[set]", *(entry(key, config[key]) for key in sorted(config))]
    return "\n".join(lines) + "\n"


def entry(key: str, value) -> str:
    if not isinstance(value, SCALARS):  # no resolved configuration holds one: say so, do not guess
        return f"# {comment_text(key)}: {comment_text(json.dumps(value, default=str))} has no sweep-file form"
    return f"{toml_key(key)} = {toml_value(value)}"


def toml_key(key: str) -> str:
    return key if BARE_KEY.fullmatch(key) else toml_string(key)


def toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):  # repr is the shortest text that reads back to the same float
        if value != value:
            return "nan"
        return repr(value) if abs(value) != float("inf") else ("inf" if value > 0 else "-inf")
    return toml_string(str(value))


def toml_string(text: str) -> str:
    """A TOML basic string: quote, backslash and control characters escaped, the rest as it is."""
    escapes = {'"': '\\"', "\\": "\\\\", "\n": "\\n", "\t": "\\t", "\r": "\\r"}
    out = []
    for char in text:
        if char in escapes:
            out.append(escapes[char])
        elif ord(char) < 0x20 or ord(char) == 0x7F:
            out.append(f"\\u{ord(char):04x}")
        else:
            out.append(char)
    return '"' + "".join(out) + '"'


def comment_text(text: str) -> str:
    return "".join(char if char.isprintable() else "?" for char in str(text))


def print_run_toml(run, *, metric: str | None = None, as_json: bool = False) -> None:
    """`igx show ID --toml`: the run as a sweep file on stdout (one format at a time)."""
    import sys

    for flag, given in (("--json", as_json), ("--metric", metric is not None)):
        if given:
            raise ConfigError(f"--toml and {flag} are two different outputs: give one of them")
    sys.stdout.write(run_as_toml(run))
