"""Which seeds a command trains: `--seeds N` (0..N-1), `--seeds A..B` (inclusive) or `--seed S`.

A sweep file takes the same forms (`seeds = 10`, `seeds = "3..9"`, `seed = 7`); the messages
name the setting as it was given, so one parser serves both.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from igx.errors import ConfigError

MAX_SEEDS = 10_000  # more is a typo: --seeds 10**12 would try to queue a trillion rows
MAX_SEED = 2**31 - 1  # the registry's seed column is a 32-bit integer on PostgreSQL
COUNT = re.compile(r"[+-]?\d+")
RANGE = re.compile(r"([+-]?\d+)\s*\.\.\s*([+-]?\d+)")


@dataclass(frozen=True)
class Seeds:
    first: int
    last: int  # inclusive

    def values(self) -> range:
        return range(self.first, self.last + 1)

    def describe(self) -> str:
        """'seed 7' for one seed, 'seeds 3..9' for several."""
        return f"seed {self.first}" if self.first == self.last else f"seeds {self.first}..{self.last}"


def parse_seeds(seeds: str | int | None, seed: int | None, *, seeds_name: str = "--seeds",
                seed_name: str = "--seed", where: str = "") -> Seeds:
    """The seeds asked for; neither given: seed 0 only. ConfigError (one line) for anything else
    than a count in 1..MAX_SEEDS, a range A..B of at most MAX_SEEDS seeds within 0..MAX_SEED, or
    a single seed within 0..MAX_SEED. `where` (" in sweep.toml") follows the setting's name."""
    if seeds is not None and seed is not None:
        raise ConfigError(f"{seed_name} and {seeds_name}{where} both choose the seeds: give one of them")
    if seed is not None:
        check_seed(f"{seed_name}{where}", seed)
        return Seeds(seed, seed)
    if seeds is None:
        return Seeds(0, 0)
    text = str(seeds).strip()
    if COUNT.fullmatch(text):
        count = int(text)
        if not 1 <= count <= MAX_SEEDS:
            bound = "at least 1" if count < 1 else f"at most {MAX_SEEDS}"
            raise ConfigError(f"{seeds_name}{where} must be {bound} (valid: 1..{MAX_SEEDS}), got {count}")
        return Seeds(0, count - 1)
    matched = RANGE.fullmatch(text)
    if matched is None:
        raise ConfigError(f"{seeds_name}{where} takes a count N (seeds 0..N-1) or an inclusive range A..B such as"
                          f" 3..9, got {text!r}")
    first, last = int(matched.group(1)), int(matched.group(2))
    for value in (first, last):
        check_seed(f"{seeds_name}{where}", value, shown=text)
    if last < first:
        raise ConfigError(f"{seeds_name} {text}{where} is empty: a range A..B needs A <= B")
    if last - first + 1 > MAX_SEEDS:
        raise ConfigError(f"{seeds_name} {text}{where} names {last - first + 1} seeds; at most {MAX_SEEDS} at once")
    return Seeds(first, last)


def check_seed(name: str, value: int, shown: str | None = None) -> None:
    if not 0 <= value <= MAX_SEED:
        given = f"{shown} (seed {value})" if shown else str(value)
        raise ConfigError(f"{name}: a seed must lie in 0..{MAX_SEED}, got {given}")
