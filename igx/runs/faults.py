"""Fault injection for the reliability tests: `IGX_FAULT=POINT:N` SIGKILLs this process the Nth
time it reaches the named point. Inert (one dictionary lookup) when the variable is unset.

Points (each placed where a crash is hardest to survive):

* `checkpoint_write`: half-way through writing a checkpoint's temp file, before fsync and replace;
* `metric_transaction`: inside the transaction that upserts metric rows, before its commit;
* `evaluation_transaction`: inside the transaction that upserts an evaluation row, before its commit;
* `checkpoint_recorded`: just after the registry committed a new checkpoint's record (whatever the
  sink still buffered then would be lost, were it not written first).

Random-moment kills (mid-rollout, mid-update) need no hook: the tests send SIGKILL at random times.
"""

from __future__ import annotations

import os
import signal
from collections import Counter

FAULT_ENV = "IGX_FAULT"
POINTS = ("checkpoint_write", "metric_transaction", "evaluation_transaction", "checkpoint_recorded")

_reached: Counter[str] = Counter()  # per process: a resumed worker counts from zero again


def fault_point(name: str) -> None:
    """Die here, as abruptly as a power cut, if `IGX_FAULT` names this point and count."""
    spec = os.environ.get(FAULT_ENV)
    if not spec:
        return
    point, _, count = spec.partition(":")
    if point != name:
        return
    _reached[name] += 1
    if _reached[name] == int(count or 1):
        os.kill(os.getpid(), signal.SIGKILL)
