"""`igx export tensorboard`: one TensorBoard run per igx run, written with TensorBoard's own writer.

Each run's folder is `{env}/{algo}/{group}/s{seed}` under the chosen directory. It holds the
evaluation curve (`eval/return_mean`, `eval/success_rate`, `eval/episode_length_mean`) and every
training metric under its registry key, all with step = frames, as TensorBoard scalars (32-bit
floats); and the run's configuration (seed aside) as hparams, with the group hash as the session
group, so TensorBoard's hparams view aggregates a group's seeds.

Exports are incremental: `.igx-export.json` in each run's folder records, per tag, the last frames
written, and a new export writes only later points, in a new event file. A folder that holds event
files but no such record was not written by igx (or lost its record): it is refused rather than
filled with duplicates.
"""

from __future__ import annotations

import json
import os
import re
import time
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

from igx.errors import ConfigError
from igx.export.series import series_of

STATE_FILE = ".igx-export.json"
STATE_FORMAT = 1
INSTALL_HINT = 'pip install "igx[tensorboard]"'
_UNSAFE = re.compile(r"[^A-Za-z0-9._=-]")


def require_tensorboard() -> None:
    try:
        import tensorboard.summary.writer.event_file_writer  # noqa: F401
    except ImportError:
        raise ConfigError(f"exporting to TensorBoard needs the tensorboard package: {INSTALL_HINT}") from None


def folder_part(text: str) -> str:
    """One path component from a registry value (which may hold `/`): nothing can climb out."""
    safe = _UNSAFE.sub("_", text)
    return safe if safe not in ("", ".", "..") else f"_{safe}"


def run_folder(root: Path, run) -> Path:
    return root / folder_part(run.env) / folder_part(run.algo) / folder_part(run.group) / f"s{run.seed}"


@dataclass
class ExportState:
    """What was already written to one run's folder."""

    run_id: str
    last_frames: dict[str, int] = field(default_factory=dict)  # tag -> last frames written
    hparams: bool = False
    seen: list | None = None  # [frames, status] of the run when last exported: unchanged, nothing to read


def read_state(folder: Path, run) -> ExportState:
    path = folder / STATE_FILE
    if not path.exists():
        if folder.is_dir() and any(folder.glob("events.out.tfevents.*")):
            raise ConfigError(f"{folder} holds TensorBoard event files that igx did not record writing (no"
                              f" {STATE_FILE}): delete the folder or export to another directory")
        return ExportState(run.id)
    try:
        saved = json.loads(path.read_text(encoding="utf-8"))
        state = ExportState(saved["run_id"], {k: int(v) for k, v in saved["last_frames"].items()},
                            bool(saved["hparams"]), saved.get("seen"))
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        raise ConfigError(f"{path} cannot be read: delete {folder} and export again") from None
    if state.run_id != run.id:
        raise ConfigError(f"{folder} holds the export of run {state.run_id}, not of run {run.id} (a run deleted"
                          " and trained again?): delete the folder or export to another directory")
    return state


def write_state(folder: Path, state: ExportState) -> None:
    record = {"format": STATE_FORMAT, "run_id": state.run_id, "last_frames": state.last_frames,
              "hparams": state.hparams, "seen": state.seen}
    scratch = folder / f".{STATE_FILE}.tmp"
    scratch.write_text(json.dumps(record, indent=1, sort_keys=True), encoding="utf-8")
    os.replace(scratch, folder / STATE_FILE)


def export_run(registry, run, root: Path, evaluations) -> int:
    """Write what is new of `run` since its last export; returns the points written."""
    folder = run_folder(root, run)
    state = read_state(folder, run)
    seen = [run.frames, run.status]
    if state.hparams and state.seen == seen:
        return 0
    fresh = {tag: [(f, v) for f, v in points if f > state.last_frames.get(tag, -1)]
             for tag, points in series_of(registry, run, evaluations).items()}
    fresh = {tag: points for tag, points in fresh.items() if points}
    if fresh or not state.hparams:
        _write_events(folder, run, fresh, with_hparams=not state.hparams)
    state.last_frames.update({tag: points[-1][0] for tag, points in fresh.items()})
    state.hparams, state.seen = True, seen
    write_state(folder, state)
    return sum(len(points) for points in fresh.values())


def _write_events(folder: Path, run, fresh: dict[str, list[tuple[int, float]]], *, with_hparams: bool) -> None:
    from tensorboard.compat.proto import event_pb2, summary_pb2
    from tensorboard.summary.writer.event_file_writer import EventFileWriter

    folder.mkdir(parents=True, exist_ok=True)
    writer = EventFileWriter(str(folder), filename_suffix=".igx")
    now = time.time()
    try:
        if with_hparams:
            writer.add_event(event_pb2.Event(wall_time=now, step=0, summary=hparams_summary(run)))
        by_step: dict[int, list] = defaultdict(list)
        for tag, points in fresh.items():
            for frames, value in points:
                by_step[frames].append(summary_pb2.Summary.Value(tag=tag, simple_value=value))
        for frames in sorted(by_step):  # in step order: TensorBoard's reader expects it
            writer.add_event(event_pb2.Event(wall_time=now, step=frames, summary=summary_pb2.Summary(value=by_step[frames])))
    finally:
        writer.close()


def hparams_summary(run):
    """The run's configuration (seed aside) as TensorBoard hparams; the session group is its group."""
    from tensorboard.plugins.hparams import summary_v2

    values = {}
    for key, value in sorted(run.config.items()):
        if key == "seed" or value is None:
            continue
        values[key] = value if isinstance(value, (bool, int, float, str)) else json.dumps(value, sort_keys=True)
    return summary_v2.hparams_pb(values, trial_id=run.group, start_time_secs=run.created_at.timestamp())
