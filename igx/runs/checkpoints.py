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

CHECKPOINT_NAME = "checkpoint.pt"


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


def read_checkpoint(path: Path) -> dict:
    try:
        payload = path.read_bytes()
        return torch.load(io.BytesIO(payload), weights_only=True)
    except Exception as exc:  # a torn or foreign file: never fall back to unsafe loading
        raise CheckpointError(f"checkpoint {path} cannot be loaded safely: {exc}") from exc


class RegistryCheckpointer:
    """The `Checkpointer` a worker gives the trainer: files on disk, index in the registry."""

    def __init__(self, registry, run_id: str, run_dir: Path):
        self.registry = registry
        self.run_id = run_id
        self.path = run_dir / CHECKPOINT_NAME

    def save(self, state: dict, frames: int) -> None:
        payload = serialise(state)
        write_atomically(self.path, payload)
        self.registry.record_checkpoint(self.run_id, path=str(self.path), sha256=sha256_of(payload), frames=frames)

    def load(self) -> dict | None:
        """The last complete checkpoint, or None for a fresh start.

        A file whose hash differs from the registry's record was fully written (the replace is
        atomic) but the process died before recording it; it is newer and still exact to resume.
        """
        if not self.path.exists():
            return None
        return read_checkpoint(self.path)
