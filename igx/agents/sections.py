"""Named timing sections at the seams of an update: where `igx bench` books the wall time.

The update path marks its parts with `with section("collect"):` ... Nobody measures in a
training run, and then a section costs one attribute test. `igx bench` installs a recorder
(`recording`) for its timed windows: each section's inclusive time is added under its nested
path, e.g. ``update/collect/env_step``. Sections are written into the code rather than
wrapped around it from outside, so that every call is booked whichever module it is called
from (a wrapper put on a module attribute misses the names other modules imported directly).

The section names, nested as the update nests them:

- ``update``: one update of a group (`igx.agents.group.update_group`);
- ``collect``: the rollouts, with ``env_step``, ``forward`` (the networks' acting pass),
  ``act`` (the data policy's choice), ``log_prob``, ``to_tensors``, ``track_episodes``;
- ``advantages``: rewards, value passes and GAE (`Trainer.prepare`);
- ``optimise``: the minibatch epochs, with ``forward``, ``loss_terms``, ``weighted_loss``,
  ``backward``, ``clip_grad_norm``, ``adam_step``.
"""

from __future__ import annotations

import time
from collections import defaultdict
from contextlib import contextmanager
from typing import Iterator


class Recorder:
    """Inclusive wall time and call count per nested section path."""

    def __init__(self):
        self.seconds: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self.path: list[str] = []

    def clear(self) -> None:
        self.seconds.clear()
        self.calls.clear()


_recorder: Recorder | None = None


class section:
    """`with section(name):` books the block's wall time under the current path + name while a
    recorder is installed; does nothing otherwise."""

    __slots__ = ("name", "start", "recorder")

    def __init__(self, name: str):
        self.name = name

    def __enter__(self) -> None:
        self.recorder = _recorder
        if self.recorder is not None:
            self.recorder.path.append(self.name)
            self.start = time.perf_counter()

    def __exit__(self, *exc) -> None:
        recorder = self.recorder
        if recorder is not None:
            elapsed = time.perf_counter() - self.start
            key = "/".join(recorder.path)
            recorder.seconds[key] += elapsed
            recorder.calls[key] += 1
            recorder.path.pop()


@contextmanager
def recording(recorder: Recorder) -> Iterator[Recorder]:
    """Book every section entered inside the block into `recorder` (one recorder at a time)."""
    global _recorder
    if _recorder is not None:
        raise RuntimeError("a section recorder is already installed")
    _recorder = recorder
    try:
        yield recorder
    finally:
        _recorder = None
