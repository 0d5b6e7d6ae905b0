"""igx bundles: runs carried from one registry to another (`igx export bundle`, `igx import`).

A bundle is a zip file (format `igx-bundle`, version 1) holding:

    manifest.json       {"format": "igx-bundle", "format_version": 1, "created_at", "igx_version",
                         "schema_version", "exported_from": {"host"}, "checkpoints": bool,
                         "metrics": bool (false: written with --no-metrics, metrics.jsonl empty),
                         "tables": {name: {"file", "rows"}}}
    runs.jsonl          one JSON object per run: every column of the registry's `runs` table,
                        plus "effective_status" (what its registry read) and, with
                        --checkpoints, "checkpoint_file" (the member below)
    events.jsonl        run_id, status, at, message: the status history
    evaluations.jsonl   run_id, frames, return_mean, return_std, episode_length_mean,
                        success_rate, episodes
    metrics.jsonl       run_id, key, frames, value: the training metrics
    tags.jsonl          run_id, key, value          notes.jsonl   run_id, at, text
    checkpoints/<run id>/checkpoint-....pt          the run's recorded checkpoint (optional)

Every table is JSON lines, sorted by run id as runs.jsonl is (then by key and frames), values
encoded as `rows.py` says. `bundle_reader.py` reads them back, checking every line; what an
import does with the runs is igx/runs/imports.py's (`importing.py` ties the two together).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import socket
import tempfile
import zipfile
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

from igx.errors import ConfigError, IgxError
from igx.export import writable_file
from igx.export.rows import encode_row
from igx.runs.imports import RunData, read_runs
from igx.runs.records import iso_utc
from igx.runs.schema import evaluations, metrics, run_annotations, run_tags, runs, status_events

FORMAT, FORMAT_VERSION = "igx-bundle", 1
MANIFEST = "manifest.json"
CHILD_TABLES = {  # name in the bundle -> (table, columns not carried)
    "events": (status_events, ("id",)),
    "evaluations": (evaluations, ()),
    "metrics": (metrics, ()),
    "tags": (run_tags, ()),
    "notes": (run_annotations, ("id",)),
}
RUN_EXTRAS = ("effective_status", "checkpoint_file")


class BundleError(IgxError):
    """A file that is not a usable bundle (not one, damaged, or from a newer igx)."""


@dataclass
class BundleCounts:
    rows: dict[str, int] = field(default_factory=dict)  # table -> rows written
    checkpoints: int = 0
    missing_checkpoints: list[str] = field(default_factory=list)  # "run: why"


# -- writing ---------------------------------------------------------------------------------


def write_bundle(registry, run_ids: list[str], path: Path, *, with_checkpoints: bool = False,
                 with_metrics: bool = True) -> BundleCounts:
    """Write the runs `run_ids` (and their checkpoints if asked; their training metrics unless
    asked not to) to the bundle `path`, replacing it only once complete."""
    path = writable_file(path, "bundle")
    counts = BundleCounts(rows={"runs": 0, **{name: 0 for name in CHILD_TABLES}})
    try:
        _write_archive(registry, sorted(run_ids), path, counts, with_checkpoints, with_metrics)
    except OSError as exc:  # a full disk, a directory we may not write in
        raise ConfigError(f"cannot write bundle {path}: {exc.strerror or exc}") from exc
    return counts


def _write_archive(registry, run_ids: list[str], path: Path, counts: BundleCounts, with_checkpoints: bool,
                   with_metrics: bool) -> None:
    with tempfile.TemporaryDirectory(dir=path.parent, prefix=".igx-bundle-") as scratch:
        folder = Path(scratch)
        carried = _write_tables(registry, run_ids, folder, counts, with_checkpoints, with_metrics)
        archive = folder / "bundle.zip"
        with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as bundle:
            bundle.writestr(MANIFEST, json.dumps(_manifest(counts, with_checkpoints, with_metrics), indent=2) + "\n")
            for name in ("runs", *CHILD_TABLES):
                bundle.write(folder / f"{name}.jsonl", f"{name}.jsonl")
            for member, source in carried:  # a checkpoint is a zip already: stored, not deflated
                bundle.write(source, member, compress_type=zipfile.ZIP_STORED)
        os.replace(archive, path)


def _write_tables(registry, run_ids, folder: Path, counts: BundleCounts, with_checkpoints: bool, with_metrics: bool):
    carried: list[tuple[str, Path]] = []
    files = {name: open(folder / f"{name}.jsonl", "w", encoding="utf-8") for name in ("runs", *CHILD_TABLES)}
    try:
        for data in read_runs(registry, run_ids, with_metrics=with_metrics):
            # a claim token fences one worker's writes in its own registry: it means nothing elsewhere
            line = {**encode_row(runs, data.row, skip=("claim_token",)), "effective_status": data.effective_status}
            if with_checkpoints:
                member = _copy_checkpoint(data, folder, counts)
                if member is not None:
                    line["checkpoint_file"] = member
                    carried.append((member, folder / member))
            _write_line(files["runs"], line, counts, "runs")
            for name, rows in _children(data).items():
                table, skip = CHILD_TABLES[name]
                for row in rows:
                    _write_line(files[name], encode_row(table, {"run_id": data.id, **row}, skip), counts, name)
    finally:
        for handle in files.values():
            handle.close()
    counts.checkpoints = len(carried)
    return carried


def _children(data: RunData) -> dict[str, list[dict]]:
    # read without metrics (--no-metrics), a run's table is there and empty: an import adds no
    # metric rows, and a later bundle with them extends the same runs (imports.py adds what a run lacks)
    return {
        "events": data.events,
        "evaluations": data.evaluations,
        "metrics": [{"key": key, "frames": frames, "value": value} for key, frames, value in data.metrics],
        "tags": [{"key": key, "value": value} for key, value in data.tags.items()],
        "notes": data.notes,
    }


_JSON = json.JSONEncoder(allow_nan=False, separators=(",", ":"))  # strict JSON: rows.py spells out NaN


def _write_line(handle, line: dict, counts: BundleCounts, name: str) -> None:
    handle.write(_JSON.encode(line) + "\n")
    counts.rows[name] += 1


def _copy_checkpoint(data: RunData, folder: Path, counts: BundleCounts) -> str | None:
    """Copy the run's recorded checkpoint into `folder` at once (a live worker prunes old ones),
    as the member it becomes; None, with the reason noted, when it is gone or is not the file
    the registry recorded (its sha256)."""
    path, expected = data.row["checkpoint_path"], data.row["checkpoint_sha256"]
    if not path:
        return None
    member = f"checkpoints/{data.id}/{Path(path).name}"
    copy = folder / member
    try:
        copy.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, copy)
        digest = sha256_of_file(copy)
    except OSError as exc:
        counts.missing_checkpoints.append(f"{data.id}: {path} cannot be read ({exc.strerror or exc})")
        return None
    if digest != expected:
        counts.missing_checkpoints.append(f"{data.id}: {path} is not the checkpoint the registry recorded")
        copy.unlink()
        return None
    return member


def sha256_of_file(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _manifest(counts: BundleCounts, with_checkpoints: bool, with_metrics: bool = True) -> dict:
    import igx
    from igx.runs.migrations import schema_version

    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "created_at": iso_utc(datetime.now(timezone.utc)),
        "igx_version": igx.__version__,
        "schema_version": schema_version(),
        "exported_from": {"host": socket.gethostname()},
        "checkpoints": with_checkpoints,
        "metrics": with_metrics,
        "tables": {name: {"file": f"{name}.jsonl", "rows": rows} for name, rows in counts.rows.items()},
    }
