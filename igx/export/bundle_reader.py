"""Reading a bundle (format in bundle.py): its manifest checked, its runs streamed in id order
with their rows, every value checked against its column; anything wrong is one BundleError that
names the member and line."""

from __future__ import annotations

import json
import re
import zipfile
import zlib
from collections.abc import Iterator
from pathlib import Path

from igx.errors import ConfigError
from igx.export.bundle import CHILD_TABLES, FORMAT, FORMAT_VERSION, MANIFEST, RUN_EXTRAS, BundleError
from igx.export.rows import BadValue, decode_row
from igx.runs.imports import RunData
from igx.runs.records import STATUSES
from igx.runs.schema import runs

RUN_ID = re.compile(r"[0-9a-f]{1,16}")  # ids are short hex; a member path is built from them


class Bundle:
    """An open bundle: its manifest checked; runs streamed with their rows, in id order."""

    def __init__(self, path: Path):
        self.path = path
        if not path.is_file():
            raise ConfigError(f"no bundle at {path} (write one with `igx export bundle FILE`)")
        try:
            self.zip = zipfile.ZipFile(path)
        except (zipfile.BadZipFile, OSError) as exc:
            raise BundleError(f"{path} is not an igx bundle ({_reason(exc)})") from None
        try:
            try:
                self.manifest = json.loads(self.zip.read(MANIFEST))
            except (zipfile.BadZipFile, zlib.error, KeyError, ValueError, OSError) as exc:
                raise BundleError(f"{path} is not an igx bundle ({_reason(exc)})") from None
            self._check_manifest()
        except BundleError:
            self.zip.close()
            raise

    def __enter__(self) -> "Bundle":
        return self

    def __exit__(self, *_: object) -> None:
        self.zip.close()

    @property
    def source(self) -> str:
        host = (self.manifest.get("exported_from") or {}).get("host")
        return f"{self.path.name} (exported {self.manifest.get('created_at')}{f' on {host}' if host else ''})"

    def _check_manifest(self) -> None:
        manifest = self.manifest
        if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
            raise BundleError(f"{self.path} is not an igx bundle (its manifest names no format {FORMAT!r})")
        version = manifest.get("format_version")
        if not isinstance(version, int) or version > FORMAT_VERSION or version < 1:
            raise BundleError(f"bundle {self.path} has format version {version!r}; this igx reads version"
                              f" {FORMAT_VERSION}: upgrade igx")

    def run_rows(self) -> Iterator[tuple[dict, str | None, str | None]]:
        """(runs row, effective status at export, checkpoint member or None), by id."""
        previous = ""
        for number, line in self._lines("runs"):
            try:
                extras = {name: line.pop(name, None) for name in RUN_EXTRAS}
                row = decode_row(runs, line)
            except BadValue as exc:
                raise self._damaged("runs", number, str(exc)) from None
            if not RUN_ID.fullmatch(row["id"]) or row["id"] <= previous:
                raise self._damaged("runs", number, f"run id {row['id']!r} is not a hex id in ascending order")
            previous = row["id"]
            effective = extras["effective_status"]
            if effective is not None and effective not in STATUSES:
                raise self._damaged("runs", number, f"effective_status {effective!r} is not a run status")
            yield row, effective, self._checked_member(row["id"], extras["checkpoint_file"], number)

    def runs(self) -> Iterator[tuple[RunData, str | None]]:
        """Every run with its events, evaluations, metrics, tags and notes; and its checkpoint member."""
        children = {name: _Grouped(self, name) for name in CHILD_TABLES}
        for row, effective, member in self.run_rows():
            data = RunData(row, effective_status=effective)
            data.events = [{k: r[k] for k in ("status", "at", "message")} for r in children["events"].take(data.id)]
            data.evaluations = [{k: v for k, v in r.items() if k != "run_id"} for r in children["evaluations"].take(data.id)]
            data.metrics = [(r["key"], r["frames"], r["value"]) for r in children["metrics"].take(data.id)]
            data.tags = {r["key"]: r["value"] for r in children["tags"].take(data.id)}
            data.notes = [{"at": r["at"], "text": r["text"]} for r in children["notes"].take(data.id)]
            yield data, member
        for grouped in children.values():
            grouped.finish()

    def read_member(self, member: str) -> bytes:
        try:
            return self.zip.read(member)
        except (KeyError, zipfile.BadZipFile, zlib.error, OSError) as exc:
            raise BundleError(f"bundle {self.path} is damaged: {member} ({_reason(exc)})") from None

    def _checked_member(self, run_id: str, member, number: int) -> str | None:
        if member is None:
            return None
        pattern = rf"checkpoints/{run_id}/checkpoint-\d+(-a\d+)?\.pt"
        if not isinstance(member, str) or not re.fullmatch(pattern, member):
            raise self._damaged("runs", number, f"checkpoint_file {member!r} is not checkpoints/{run_id}/checkpoint-*.pt")
        return member

    def _lines(self, name: str) -> Iterator[tuple[int, dict]]:
        member = ((self.manifest.get("tables") or {}).get(name) or {}).get("file")
        if member is None:
            return  # a table this bundle does not carry reads as empty
        try:
            with self.zip.open(member) as raw:
                for number, text in enumerate(raw, start=1):
                    yield number, self._parsed(name, number, text)
        except (KeyError, zipfile.BadZipFile, zlib.error, OSError) as exc:
            raise BundleError(f"bundle {self.path} is damaged: {member} ({_reason(exc)})") from None

    def _parsed(self, name: str, number: int, text: bytes) -> dict:
        try:
            line = json.loads(text)
        except ValueError as exc:  # UnicodeDecodeError too
            raise self._damaged(name, number, f"not JSON ({exc})") from None
        if not isinstance(line, dict):
            raise self._damaged(name, number, "not a JSON object")
        return line

    def _damaged(self, name: str, number: int, why: str) -> BundleError:
        return BundleError(f"bundle {self.path} is damaged: {name}.jsonl line {number}: {why}")


class _Grouped:
    """One child table read alongside runs.jsonl: `take(run_id)` returns that run's rows, which
    must come next (the tables are sorted by run id, as runs.jsonl is)."""

    def __init__(self, bundle: Bundle, name: str):
        self.bundle, self.name = bundle, name
        self.table, self.skip = CHILD_TABLES[name]
        self.lines = bundle._lines(name)
        self.head = self._next()

    def _next(self) -> tuple[int, dict] | None:
        for number, line in self.lines:
            try:
                return number, decode_row(self.table, line, self.skip)
            except BadValue as exc:
                raise self.bundle._damaged(self.name, number, str(exc)) from None
        return None

    def take(self, run_id: str) -> list[dict]:
        rows = []
        while self.head is not None and self.head[1]["run_id"] <= run_id:
            number, row = self.head
            if row["run_id"] != run_id:
                raise self.bundle._damaged(self.name, number, f"run {row['run_id']} is not in runs.jsonl (or out of order)")
            rows.append(row)
            self.head = self._next()
        return rows

    def finish(self) -> None:
        if self.head is not None:
            number, row = self.head
            raise self.bundle._damaged(self.name, number, f"run {row['run_id']} is not in runs.jsonl (or out of order)")


def _reason(exc: BaseException) -> str:
    return str(exc) or type(exc).__name__
