"""`igx export curves`: the tidy table of evaluation points (or training metrics) as CSV or Parquet.

One row per evaluation point: the run's identity, the point, then `config.<key>` for every
configuration key whose value differs between the selected groups (a key some group lacks reads
empty), so a plot can colour by what was varied, then `tag.<key>` for every `igx tag` key any
selected run carries (empty where a run lacks it). Seed, algorithm and environment are columns of
their own, never configuration columns. The file is written beside its final name and moved into place when complete.
"""

from __future__ import annotations

import csv
import json
import os
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

from igx.errors import ConfigError
from igx.export import writable_file
from igx.report.frame import evaluations_of

CURVE_COLUMNS = ("run_id", "group", "algo", "env", "seed", "frames", "return_mean", "return_std",
                 "episode_length_mean", "success_rate", "episodes")
METRIC_COLUMNS = ("run_id", "key", "frames", "value")
SUFFIXES = {".csv": "csv", ".parquet": "parquet"}
CONFIG_PREFIX = "config."
TAG_PREFIX = "tag."
IDENTITY_KEYS = ("seed", "algo", "env")
PARQUET_HINT = "writing Parquet needs pyarrow (or fastparquet): pip install 'igx[parquet]', or write a .csv file"


def file_format(path: Path) -> str:
    """'csv' or 'parquet' from the file's suffix; ConfigError for another, and for Parquet
    without an engine to write it (checked before anything is read)."""
    fmt = SUFFIXES.get(path.suffix.lower())
    if fmt is None:
        raise ConfigError(f"{path}: the file name must end in .csv or .parquet")
    if fmt == "parquet" and not parquet_engine_installed():
        raise ConfigError(PARQUET_HINT)
    writable_file(path, "curves")
    return fmt


def parquet_engine_installed() -> bool:
    import importlib.util

    return any(importlib.util.find_spec(name) is not None for name in ("pyarrow", "fastparquet"))


def differing_config_keys(runs) -> list[str]:
    """Configuration keys whose values are not the same in every selected group (the seed,
    algorithm and environment are columns of their own)."""
    configs = {run.group: {k: v for k, v in run.config.items() if k not in IDENTITY_KEYS} for run in runs}
    keys = sorted({key for config in configs.values() for key in config})
    return [key for key in keys if len({_value_text(config, key) for config in configs.values()}) > 1]


def _value_text(config: dict, key: str) -> str | None:
    return json.dumps(config[key], sort_keys=True, default=str) if key in config else None


def tag_keys(tags: dict[str, dict[str, str]]) -> list[str]:
    """Every tag key any selected run carries (`tags`: run id -> its tags)."""
    return sorted({key for run_tags in tags.values() for key in run_tags})


def curve_columns(config_keys: list[str], tag_keys: list[str] = ()) -> list[str]:
    return [*CURVE_COLUMNS, *(CONFIG_PREFIX + key for key in config_keys), *(TAG_PREFIX + key for key in tag_keys)]


def curve_rows(registry, runs, config_keys: list[str], tags: dict[str, dict[str, str]] | None = None) -> Iterator[list]:
    """Every evaluation point of `runs` (in their order), by frames; `tags` (run id -> tags)
    adds one column per tag key."""
    points = evaluations_of(registry, [run.id for run in runs])
    tags = tags or {}
    keys_of_tags = tag_keys(tags)
    for run in runs:
        settings = [run.config.get(key) for key in config_keys]
        settings += [tags.get(run.id, {}).get(key) for key in keys_of_tags]
        for point in points[run.id]:
            yield [run.id, run.group, run.algo, run.env, run.seed, point.frames, point.return_mean,
                   point.return_std, point.episode_length_mean, point.success_rate, point.episodes, *settings]


def metric_rows(registry, runs) -> Iterator[list]:
    """Every training metric row of `runs` (in their order), by key then frames."""
    for run in runs:
        for key, frames, value in registry.metrics(run.id):
            yield [run.id, key, frames, value]


def write_table(path: Path, fmt: str, columns: list[str], rows: Iterable[list]) -> int:
    """Write the rows to `path` (replacing it once complete); returns how many."""
    path = path.expanduser().absolute()
    try:
        handle, scratch = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        os.close(handle)
    except OSError as exc:
        raise ConfigError(f"cannot write {path}: {exc.strerror or exc}") from exc
    try:
        count = _write_csv(scratch, columns, rows) if fmt == "csv" else _write_parquet(scratch, columns, rows)
        os.replace(scratch, path)
    except OSError as exc:
        Path(scratch).unlink(missing_ok=True)
        raise ConfigError(f"cannot write {path}: {exc.strerror or exc}") from exc
    except BaseException:
        Path(scratch).unlink(missing_ok=True)
        raise
    return count


def _write_csv(target: str, columns: list[str], rows: Iterable[list]) -> int:
    count = 0
    with open(target, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([_cell(value) for value in row])
            count += 1
    return count


def _cell(value):
    """A CSV cell: numbers as Python writes them (exact), nested values as JSON, None empty."""
    if isinstance(value, (dict, list, tuple)):
        return json.dumps(value, sort_keys=True)
    return "" if value is None else value


def _write_parquet(target: str, columns: list[str], rows: Iterable[list]) -> int:
    import pandas as pd

    frame = pd.DataFrame.from_records(list(rows), columns=columns)
    for column in columns:
        if column.startswith(CONFIG_PREFIX):
            frame[column] = _parquet_column(frame[column])
    frame.to_parquet(target, index=False)
    return len(frame)


def _parquet_column(values):
    """A configuration column Parquet can type: one scalar type (ints with floats read as floats)
    stays as it is; anything mixed or nested becomes its JSON text."""
    kinds = {type(value) for value in values if value is not None}
    if kinds <= {int, float} and kinds:
        gaps = values.isna().any()
        return values.astype("float64") if float in kinds or gaps else values.astype("int64")
    if len(kinds) <= 1 and not kinds & {dict, list, tuple}:
        return values
    return values.map(lambda value: None if value is None else json.dumps(value, sort_keys=True, default=str))
