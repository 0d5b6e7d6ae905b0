"""Atomic checkpoints under $IGX_HOME/runs/<id>/, indexed by the registry.

Written to a temp file in the same directory, flushed and fsynced, moved into place with
`os.replace`, then the directory is fsynced; the registry records the file's sha256 only after the
replace. So a checkpoint interrupted mid-write leaves the previous one intact and usable; a write
that fails (a full disk) removes its temp file and says so. Loading verifies the sha256 first and
uses `torch.load(weights_only=True)` only: no pickle ever runs code.
"""

from __future__ import annotations

import hashlib
import io
import os
from pathlib import Path

import torch

from igx.errors import IgxError
from igx.runs.faults import fault_point

CHECKPOINT_PREFIX = "checkpoint-"
TEMP_MARK = ".tmp-"  # `.checkpoint-<frames>.pt.tmp-<pid>`: a write in progress, or one that died
KEEP = 2  # the newest and the one before it, so a corrupt newest still leaves a valid one


class CheckpointError(IgxError):
    pass


def write_atomically(path: Path, payload: bytes, *, fault: str | None = None) -> None:
    """Temp file, fsync, replace, fsync the directory. A failed write (OSError) removes its temp file,
    so a full disk is not left fuller; `fault` names the fault point half-way through (faults.py)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}{TEMP_MARK}{os.getpid()}")
    data = memoryview(payload)
    try:
        with open(tmp, "wb") as handle:
            handle.write(data[: len(data) // 2])
            if fault is not None:
                fault_point(fault)
            handle.write(data[len(data) // 2 :])
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    directory = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(directory)
    finally:
        os.close(directory)


def serialise(state: dict) -> bytes:
    buffer = io.BytesIO()
    torch.save(state, buffer)
    return buffer.getvalue()


def sha256_of(payload: bytes) -> str:
    return hashlib.sha256(payload).hexdigest()


def checkpoint_path(run_dir: Path, frames: int) -> Path:
    return run_dir / f"{CHECKPOINT_PREFIX}{frames:012d}.pt"


def digest_path(path: Path) -> Path:
    return path.with_name(path.name + ".sha256")


def checkpoints_in(run_dir: Path) -> list[Path]:
    """Checkpoint files, newest (most frames) first."""
    return sorted(run_dir.glob(f"{CHECKPOINT_PREFIX}*.pt"), reverse=True)


def frames_of(path: Path) -> int:
    return int(path.stem[len(CHECKPOINT_PREFIX):])


def remove_checkpoint(path: Path) -> None:
    path.unlink(missing_ok=True)
    digest_path(path).unlink(missing_ok=True)


def remove_leftovers(run_dir: Path) -> None:
    """Temp files of writes that died, and digests whose checkpoint never made it into place.
    Only the worker that claimed the run writes here, so nothing else can be mid-write."""
    for tmp in run_dir.glob(f".{CHECKPOINT_PREFIX}*{TEMP_MARK}*"):
        tmp.unlink(missing_ok=True)
    for digest in run_dir.glob(f"{CHECKPOINT_PREFIX}*.pt.sha256"):
        if not digest.with_suffix("").exists():
            digest.unlink(missing_ok=True)


def read_checkpoint(path: Path, expected_sha256: str | None = None) -> dict:
    """Verify the file's sha256 (when known) before unpickling anything, then load tensors only."""
    try:
        payload = path.read_bytes()
    except OSError as exc:
        raise CheckpointError(f"checkpoint {path} cannot be read: {exc.strerror or exc}") from exc
    if expected_sha256 is not None and sha256_of(payload) != expected_sha256:
        raise CheckpointError(f"checkpoint {path} is corrupt: its sha256 differs from the one recorded")
    try:
        return torch.load(io.BytesIO(payload), weights_only=True)
    except Exception as exc:  # a torn or foreign file: never fall back to unsafe loading
        raise CheckpointError(f"checkpoint {path} cannot be loaded safely: {str(exc).splitlines()[0]}") from exc


def recorded_digest(path: Path) -> str | None:
    try:
        return digest_path(path).read_text().strip() or None
    except OSError:
        return None


class RegistryCheckpointer:
    """The `Checkpointer` a worker gives the trainer: files on disk, index in the registry.

    Each checkpoint is `checkpoint-<frames>.pt` with its sha256 beside it (written first), and the
    registry records path and digest after the replace. Loading takes the newest file whose digest
    verifies; a corrupt or unsafe one is reported and the one before it used; with none valid the
    run restarts from the beginning, which is exact too (training is deterministic).
    """

    def __init__(self, registry, run_id: str, run_dir: Path, log=None):
        self.registry = registry
        self.run_id = run_id
        self.run_dir = run_dir
        self.log = log
        self.saved_frames: int | None = None

    def save(self, state: dict, frames: int) -> None:
        if frames == self.saved_frames:  # a stop right after a scheduled checkpoint: nothing new
            return
        payload = serialise(state)
        digest = sha256_of(payload)
        path = checkpoint_path(self.run_dir, frames)
        try:
            write_atomically(digest_path(path), digest.encode())
            write_atomically(path, payload, fault="checkpoint_write")
        except OSError as exc:
            raise CheckpointError(self.write_failure(path, exc)) from exc
        self.registry.record_checkpoint(self.run_id, path=str(path), sha256=digest, frames=frames)
        self.saved_frames = frames
        self.prune(frames)

    def write_failure(self, path: Path, exc: OSError) -> str:
        kept = [p for p in checkpoints_in(self.run_dir) if p != path]
        fallback = f"its checkpoint at {frames_of(kept[0])} frames" if kept else "the beginning"
        return (f"cannot write checkpoint {path}: {exc.strerror or exc}; the run can resume from"
                f" {fallback} (`igx resume {self.run_id}`) once the problem is fixed")

    def prune(self, frames: int) -> None:
        """Keep the newest KEEP checkpoints up to `frames` (the one just written). Any with more
        frames were rejected when this attempt loaded (corrupt), so they must not crowd out the
        valid ones: otherwise a run could keep restarting from scratch."""
        for path in checkpoints_in(self.run_dir):
            if frames_of(path) > frames:
                remove_checkpoint(path)
        for old in checkpoints_in(self.run_dir)[KEEP:]:
            remove_checkpoint(old)
        remove_leftovers(self.run_dir)

    def load(self) -> dict | None:
        """The newest checkpoint whose sha256 verifies; None (start over) when there is none."""
        remove_leftovers(self.run_dir)
        candidates = checkpoints_in(self.run_dir)
        for path in candidates:
            digest = recorded_digest(path)
            if digest is None:
                self.warn(f"checkpoint {path} has no sha256 beside it, so it cannot be verified:"
                          " not loaded; trying an earlier checkpoint")
                continue
            try:
                return read_checkpoint(path, digest)
            except CheckpointError as exc:
                self.warn(f"{exc}; trying an earlier checkpoint")
        if candidates:
            self.warn("no valid checkpoint left; restarting the run from the beginning")
        return None

    def warn(self, message: str) -> None:
        if self.log is not None:
            self.log.warning(message)
