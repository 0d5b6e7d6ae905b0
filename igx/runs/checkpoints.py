"""Atomic, versioned checkpoints under <storage>/<run id>/, indexed by the registry.

Written to a temp file in the same directory, flushed and fsynced, moved into place with
`os.replace`, then the directory is fsynced; the registry records the file's sha256 only after the
replace. So a checkpoint interrupted mid-write leaves the previous one intact and usable; a write
that fails (a full disk) removes its temp file and says so. Loading verifies the sha256 first and
uses `torch.load(weights_only=True)` only: no pickle ever runs code.

Each file belongs to one claim of its run, `checkpoint-<frames>-a<attempt>.pt` (`Run.attempts` grows
at every claim): a worker whose claim is gone may still be writing, so pruning never touches the
files of a later attempt, and loading takes only what the registry recorded (see `loadable`).
Every checkpoint carries CHECKPOINT_FORMAT; one this igx cannot read is named, never half-used.
"""

from __future__ import annotations

import hashlib
import io
import os
import re
from collections.abc import Callable
from pathlib import Path

import torch

from igx.errors import IgxError
from igx.runs.faults import fault_point

CHECKPOINT_PREFIX = "checkpoint-"
TEMP_MARK = ".tmp-"  # `.checkpoint-<frames>-a<attempt>.pt.tmp-a<attempt>-<pid>`: a write in progress, or one that died
KEEP = 2  # the newest and the one before it, so a corrupt newest still leaves a valid one
CHECKPOINT_FORMAT = 1  # bump when the state's layout changes; a file without FORMAT_KEY is format 1
FORMAT_KEY = "checkpoint_format"
# `checkpoint-<frames:012d>-a<attempt:06d>.pt`; the old `checkpoint-<frames:012d>.pt` reads as attempt 0
CHECKPOINT_NAME = re.compile(r"checkpoint-(\d+)(?:-a(\d+))?\.pt")
TEMP_ATTEMPT = re.compile(r"\.tmp-a(\d+)-\d+$")  # an old `.tmp-<pid>` has none: attempt 0
# what applying a state that does not fit the trainer raises (a missing key, a wrong shape or type)
APPLY_ERRORS = (KeyError, ValueError, RuntimeError, TypeError)
REMEDY = ("resume with the igx version that wrote it, or delete the run's checkpoints (checkpoint-* in {run_dir})"
          " to retrain from the start")


class CheckpointError(IgxError):
    pass


class IncompatibleCheckpoint(Exception):
    """A checkpoint that verifies and loads safely but is not for this igx (another format
    version, or a state the trainer does not accept): unlike a corrupt one, restarting from
    scratch would silently throw away training, so it is named instead."""


def write_atomically(path: Path, payload: bytes, *, fault: str | None = None, tag: str = "") -> None:
    """Temp file, fsync, replace, fsync the directory. A failed write (OSError) removes its temp file,
    so a full disk is not left fuller; `fault` names the fault point half-way through (faults.py);
    `tag` goes into the temp file's name before the pid (the attempt, see `temp_tag`)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}{TEMP_MARK}{tag}{os.getpid()}")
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


def checkpoint_path(run_dir: Path, frames: int, attempt: int = 0) -> Path:
    return run_dir / f"{CHECKPOINT_PREFIX}{frames:012d}-a{attempt:06d}.pt"


def temp_tag(attempt: int) -> str:
    return f"a{attempt}-"


def digest_path(path: Path) -> Path:
    return path.with_name(path.name + ".sha256")


def name_of(path: Path) -> tuple[int, int] | None:
    """(frames, attempt) of a checkpoint file's name, either form; None for any other name."""
    match = CHECKPOINT_NAME.fullmatch(path.name)
    return (int(match[1]), int(match[2] or 0)) if match else None


def checkpoints_in(run_dir: Path) -> list[Path]:
    """Checkpoint files, newest (most frames, then latest attempt) first."""
    found = [path for path in run_dir.glob(f"{CHECKPOINT_PREFIX}*.pt") if name_of(path) is not None]
    return sorted(found, key=name_of, reverse=True)


def frames_of(path: Path) -> int:
    return name_of(path)[0]


def attempt_of(path: Path) -> int:
    return name_of(path)[1]


def remove_checkpoint(path: Path) -> None:
    path.unlink(missing_ok=True)
    digest_path(path).unlink(missing_ok=True)


def remove_leftovers(run_dir: Path, *, up_to_attempt: int) -> None:
    """Temp files of writes that died, and digests whose checkpoint never made it into place, of
    attempts up to `up_to_attempt`. Those of a later attempt may be a live worker's write in
    progress (its digest is written before its checkpoint), so they are left alone."""
    for tmp in run_dir.glob(f".{CHECKPOINT_PREFIX}*{TEMP_MARK}*"):
        match = TEMP_ATTEMPT.search(tmp.name)
        if (int(match[1]) if match else 0) <= up_to_attempt:
            tmp.unlink(missing_ok=True)
    for digest in run_dir.glob(f"{CHECKPOINT_PREFIX}*.pt.sha256"):
        checkpoint = digest.with_suffix("")
        named = name_of(checkpoint)
        if named is not None and named[1] <= up_to_attempt and not checkpoint.exists():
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


def format_version(state: dict) -> object:
    """The format a loaded checkpoint declares; one without the key is the first format."""
    return state.get(FORMAT_KEY, 1)


def without_format(state: dict) -> dict:
    return {key: value for key, value in state.items() if key != FORMAT_KEY}


def first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def write_checkpoint_files(path: Path, state: dict, tag: str = "") -> str:
    """A checkpoint's two files: its sha256 beside it (written first), then the state, each
    written atomically. Returns the digest."""
    payload = serialise({**state, FORMAT_KEY: CHECKPOINT_FORMAT})
    digest = sha256_of(payload)
    write_atomically(digest_path(path), digest.encode(), tag=tag)
    write_atomically(path, payload, fault="checkpoint_write", tag=tag)
    return digest


class RegistryCheckpointer:
    """The `Checkpointer` a worker gives the trainer: files on disk, index in the registry.

    One instance serves one claim: `attempt` is the run's `attempts` when claimed, and `registry`
    is the worker's fenced view of it (`igx.runs.claims.ClaimedRegistry`). Each checkpoint is
    `checkpoint-<frames>-a<attempt>.pt` with its sha256 beside it (written first), and the
    registry records path and digest after the replace. Loading takes the newest recorded file
    that verifies and fits; a corrupt or unsafe one is reported and the one before it used; with
    none valid the run restarts from the beginning, which is exact too (training is
    deterministic). One that is valid but not for this igx stops the resume instead (`load`).
    """

    def __init__(self, registry, run_id: str, run_dir: Path, log=None, attempt: int = 0):
        self.registry = registry
        self.run_id = run_id
        self.run_dir = run_dir
        self.log = log
        self.attempt = attempt
        self.saved_frames: int | None = None

    # -- saving -----------------------------------------------------------------------------

    def save(self, state: dict, frames: int) -> None:
        """Write, record, prune. `ClaimLost` from recording propagates with nothing pruned: this
        claim is over, and whatever is on disk now belongs to the claim that replaced it."""
        if frames == self.saved_frames:  # a stop right after a scheduled checkpoint: nothing new
            return
        path = checkpoint_path(self.run_dir, frames, self.attempt)
        try:
            digest = write_checkpoint_files(path, state, tag=temp_tag(self.attempt))
        except OSError as exc:
            raise CheckpointError(self.write_failure(path, exc)) from exc
        self.registry.record_checkpoint(self.run_id, path=str(path), sha256=digest, frames=frames)
        self.saved_frames = frames
        self.prune(frames)

    def write_failure(self, path: Path, exc: OSError) -> str:
        return (f"cannot write checkpoint {path}: {exc.strerror or exc}; the run can resume from"
                f" {self.resume_point()} (`igx resume {self.run_id}`) once the problem is fixed")

    def resume_point(self) -> str:
        """What a resume would load: the recorded checkpoint (`loadable`), not the newest file."""
        try:
            recorded = self.registry.get(self.run_id).checkpoint_frames
        except Exception:  # noqa: BLE001 - the registry may share the failing disk: report the write
            return "its last recorded checkpoint"
        return f"its checkpoint at {recorded} frames" if recorded is not None else "the beginning"

    def prune(self, frames: int) -> None:
        """Among this attempt's files and earlier ones (a later attempt's are a newer claim's,
        never ours to delete): remove those with more frames than `frames` (the one just
        written), which were rejected on load or never recorded, so that they cannot crowd out
        the valid ones (a run could keep restarting from scratch); remove earlier attempts' copies
        at `frames` itself (the same state, deterministic training); keep the newest KEEP."""
        ours = [path for path in checkpoints_in(self.run_dir) if attempt_of(path) <= self.attempt]
        stale = [path for path in ours if frames_of(path) > frames
                 or (frames_of(path) == frames and attempt_of(path) < self.attempt)]
        kept = [path for path in ours if path not in stale]
        for path in stale + kept[KEEP:]:
            remove_checkpoint(path)
        remove_leftovers(self.run_dir, up_to_attempt=self.attempt)

    # -- loading ----------------------------------------------------------------------------

    def load(self, apply: Callable[[dict], None] | None = None) -> bool | dict | None:
        """Apply the newest usable checkpoint: True when one was applied, False to train from the
        beginning (none recorded, or every one corrupt or unsafe; said in the run's log).

        Candidates (`loadable`) are tried newest first; one that is corrupt, unverifiable or
        unsafe, of another format version, or whose state `apply` rejects (APPLY_ERRORS) is
        reported in the run's log and the one before it tried. If none applied and one was
        rejected only for its format or structure, CheckpointError names it (see REMEDY): a
        silent restart would throw its training away.

        Assumes `apply` leaves the trainer either fully loaded or fit to be loaded again: a
        failed apply is followed by another apply (which must set every part of the state, as
        `Trainer.load_state_dict` does) or by this CheckpointError, never by training from a
        half-applied state. Without `apply` (the loop before it passed one): the state of the
        newest checkpoint that verifies and has this format, or None.
        """
        if apply is None:
            chosen: list[dict] = []
            self.load(chosen.append)
            return chosen[0] if chosen else None
        remove_leftovers(self.run_dir, up_to_attempt=self.attempt)
        candidates = self.loadable()
        incompatible: list[str] = []
        for path in candidates:
            try:
                self.apply_one(path, apply)
                return True
            except IncompatibleCheckpoint as exc:
                incompatible.append(str(exc))
                self.warn(f"{exc}; trying an earlier checkpoint")
            except CheckpointError as exc:
                self.warn(f"{exc}; trying an earlier checkpoint")
        if incompatible:
            raise CheckpointError(f"{incompatible[0]}: {REMEDY.format(run_dir=self.run_dir)}")
        if candidates:
            self.warn("no valid checkpoint left; restarting the run from the beginning")
        return False

    def loadable(self) -> list[Path]:
        """The checkpoints the registry covers, newest first: at most the frames it recorded. A
        file above them was written by a worker whose claim was already gone, or written but not
        yet recorded when its worker died: its metric rows may be missing from the registry."""
        recorded = self.registry.get(self.run_id).checkpoint_frames
        files = checkpoints_in(self.run_dir)
        covered = [path for path in files if recorded is not None and frames_of(path) <= recorded]
        for path in files:
            if path not in covered:
                self.note(f"checkpoint {path} is not recorded in the registry"
                          f" (which has {recorded if recorded is not None else 'none'}): not loaded")
        return covered

    def apply_one(self, path: Path, apply: Callable[[dict], None]) -> None:
        """CheckpointError: the file is unusable (corrupt, unverifiable, unsafe);
        IncompatibleCheckpoint: it is sound but not for this igx."""
        digest = recorded_digest(path)
        if digest is None:
            raise CheckpointError(f"checkpoint {path} has no sha256 beside it, so it cannot be verified: not loaded")
        state = read_checkpoint(path, digest)
        if not isinstance(state, dict):
            raise IncompatibleCheckpoint(f"checkpoint {path} holds a {type(state).__name__}, not a training state")
        version = format_version(state)
        if type(version) is not int or version != CHECKPOINT_FORMAT:  # a tensor or string is no version
            raise IncompatibleCheckpoint(f"checkpoint {path} has format version {version};"
                                         f" this igx reads {CHECKPOINT_FORMAT}")
        try:
            apply(without_format(state))
        except (CheckpointError, *APPLY_ERRORS) as exc:
            raise IncompatibleCheckpoint(f"checkpoint {path} (format version {version}) does not fit"
                                         f" this igx's trainer ({first_line(exc)})") from exc

    def warn(self, message: str) -> None:
        if self.log is not None:
            self.log.warning(message)

    def note(self, message: str) -> None:
        if self.log is not None:
            self.log.info(message)
