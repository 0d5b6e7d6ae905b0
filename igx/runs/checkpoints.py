"""Atomic checkpoints under $IGX_HOME/runs/<id>/, indexed by the registry.

Written to a temp file in the same directory, flushed and fsynced, moved into place with
`os.replace`, then the directory is fsynced; the registry records the file's sha256 only after the
replace. So a checkpoint interrupted mid-write leaves the previous one intact and usable. Loading
uses `torch.load(weights_only=True)` only: no pickle ever runs code.
"""

from __future__ import annotations

import hashlib
import io
import os
from pathlib import Path

import torch

from igx.errors import IgxError

CHECKPOINT_PREFIX = "checkpoint-"
KEEP = 2  # the newest and the one before it, so a corrupt newest still leaves a valid one


class CheckpointError(IgxError):
    pass


def write_atomically(path: Path, payload: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "wb") as handle:
        handle.write(payload)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)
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
        write_atomically(digest_path(path), digest.encode())
        write_atomically(path, payload)
        self.registry.record_checkpoint(self.run_id, path=str(path), sha256=digest, frames=frames)
        self.saved_frames = frames
        self.prune()

    def prune(self) -> None:
        for old in checkpoints_in(self.run_dir)[KEEP:]:
            old.unlink(missing_ok=True)
            digest_path(old).unlink(missing_ok=True)

    def load(self) -> dict | None:
        candidates = checkpoints_in(self.run_dir)
        for path in candidates:
            try:
                return read_checkpoint(path, recorded_digest(path))
            except CheckpointError as exc:
                self.warn(f"{exc}; trying an earlier checkpoint")
        if candidates:
            self.warn("no valid checkpoint left; restarting the run from the beginning")
        return None

    def warn(self, message: str) -> None:
        if self.log is not None:
            self.log.warning(message)
