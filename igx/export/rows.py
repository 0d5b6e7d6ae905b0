"""Registry rows as strict JSON and back, column by column, driven by the registry's own tables.

Datetimes are ISO 8601 UTC with a `Z`; floats that JSON has no number for are the strings
"NaN", "Infinity" and "-Infinity" (protobuf's JSON mapping); a metric's NaN is null, as the
registry stores it. Decoding checks every value against its column (type, nullability), so a
damaged or hand-edited bundle is refused with the line and column that are wrong.
"""

from __future__ import annotations

import functools
import math
from datetime import datetime, timezone

import sqlalchemy as sa

from igx.runs.records import iso_utc
from igx.runs.schema import UTCDateTime

NON_FINITE = {"NaN": math.nan, "Infinity": math.inf, "-Infinity": -math.inf}


class BadValue(ValueError):
    """A value that does not fit its column; the message names the column."""


def encode_float(value: float | None) -> float | str | None:
    if value is None or math.isfinite(value):
        return value
    return "NaN" if math.isnan(value) else ("Infinity" if value > 0 else "-Infinity")


def decode_float(value, column: str) -> float:
    kind = type(value)
    if kind is float or kind is int:
        return float(value)
    if kind is str and value in NON_FINITE:
        return NON_FINITE[value]
    raise BadValue(f"{column} must be a number, not {value!r}")


def parse_time(value, column: str) -> datetime:
    if not isinstance(value, str) or not value.endswith("Z"):
        raise BadValue(f"{column} must be an ISO 8601 UTC time ending in Z, not {value!r}")
    try:
        return datetime.fromisoformat(value[:-1]).replace(tzinfo=timezone.utc)
    except ValueError:
        raise BadValue(f"{column} must be an ISO 8601 UTC time, not {value!r}") from None


def encode_row(table: sa.Table, row: dict, skip: tuple[str, ...] = ()) -> dict:
    """`row` (a dict of `table`'s columns) as JSON values."""
    encoded = {}
    for name, encode in _encoders(table, skip):
        if name in row:
            value = row[name]
            encoded[name] = value if encode is None else encode(value)
    return encoded


@functools.cache
def _encoders(table: sa.Table, skip: tuple[str, ...]) -> tuple:
    """(name, encoder or None) per column of `table`, worked out once per table."""
    found = []
    for column in table.columns:
        if column.name not in skip:
            kind = column.type
            found.append((column.name, iso_utc if isinstance(kind, UTCDateTime)
                          else encode_float if isinstance(kind, sa.Float) else None))
    return tuple(found)


def decode_row(table: sa.Table, line: dict, skip: tuple[str, ...] = ()) -> dict:
    """A JSON object back into `table`'s columns; BadValue names what does not fit. A missing
    nullable column reads None (a bundle from an igx whose schema lacked it)."""
    known, decoders = _decoders(table, skip)
    if not line.keys() <= known:
        raise BadValue(f"unknown field {sorted(line.keys() - known)[0]!r} (a newer igx wrote this bundle? upgrade igx)")
    row = {}
    for name, nullable, decode in decoders:
        value = line.get(name)
        if value is None:
            if not nullable:
                raise BadValue(f"{name} is missing")
            row[name] = None
        else:
            row[name] = decode(value, name)
    return row


@functools.cache
def _decoders(table: sa.Table, skip: tuple[str, ...]) -> tuple[frozenset, tuple]:
    """The names `table` accepts, and (name, nullable, decoder) per column: worked out once per
    table, since a bundle holds a row per metric point."""
    columns = [column for column in table.columns if column.name not in skip]
    decoders = tuple((column.name, column.nullable, _decoder(column.type)) for column in columns)
    return frozenset(column.name for column in columns), decoders


def _decoder(kind):
    if isinstance(kind, UTCDateTime):
        return parse_time
    if isinstance(kind, sa.Float):
        return decode_float
    if isinstance(kind, sa.Boolean):
        return _boolean
    if isinstance(kind, sa.Integer):  # BigInteger too
        return _integer
    if isinstance(kind, sa.JSON):
        return _json_object
    length = getattr(kind, "length", None)
    return lambda value, name: _string(value, name, length)


def _boolean(value, name: str) -> bool:
    if not isinstance(value, bool):
        raise BadValue(f"{name} must be true or false, not {value!r}")
    return value


def _integer(value, name: str) -> int:
    if type(value) is not int:  # a bool is no count
        raise BadValue(f"{name} must be an integer, not {value!r}")
    return value


def _json_object(value, name: str) -> dict:
    if not isinstance(value, dict):
        raise BadValue(f"{name} must be a JSON object")
    return value


def _string(value, name: str, length: int | None) -> str:
    if not isinstance(value, str):
        raise BadValue(f"{name} must be a string, not {value!r}")
    if length and len(value) > length:
        raise BadValue(f"{name} is longer than {length} characters")
    return value
