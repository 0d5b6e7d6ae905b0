"""Is the process that owns a running run still there?

A pid alone is not an identity: pids are reused, so a run records (host, pid, process start time)
and a process counts as the owner only while all three match. Only the host can tell; from another
host the answer is "cannot know" (None) and the heartbeat's age decides alone.
"""

from __future__ import annotations

import functools
import os
import socket
import subprocess
import time
from datetime import datetime, timedelta

HEARTBEAT_SECONDS = 10
LOST_AFTER_SECONDS = 60

# Linux derives a start time from the boot time, which some kernels report with a second of jitter
# between reads; a reused pid would have to be reused within this window to fool the check.
START_TIME_TOLERANCE_SECONDS = 2.0

_PROC = "/proc"


@functools.cache
def current_host() -> str:
    return socket.gethostname()


def process_start_time(pid: int) -> float | None:
    """When process `pid` started, in epoch seconds; None if there is no such process."""
    if pid is None or pid <= 0:
        return None
    if os.path.exists(f"{_PROC}/self/stat"):
        stat = _read_proc_stat(pid)
        return None if stat is None else stat[1]
    return _start_time_from_ps(pid)


def process_alive(host: str, pid: int, start_time: float | None) -> bool | None:
    """Whether (host, pid, start_time) names a live process; None when `host` is not this host."""
    if host != current_host() or pid is None:
        return None
    if os.path.exists(f"{_PROC}/self/stat"):
        stat = _read_proc_stat(pid)
        if stat is None or stat[0] in ("Z", "X"):  # a zombie has exited, it just was not reaped
            return False
        observed: float | None = stat[1]
    else:
        exists = _pid_exists(pid)
        if not exists:
            return exists  # False, or None where this platform cannot tell
        observed = _start_time_from_ps(pid)
    if start_time is None or observed is None:
        return True  # the pid is there and nothing finer can be compared
    return abs(observed - start_time) <= START_TIME_TOLERANCE_SECONDS


def heartbeat_is_lost(
    heartbeat_at: datetime | None,
    host: str | None,
    pid: int | None,
    pid_start_time: float | None,
    now: datetime,
) -> bool:
    """The `lost` rule for a running run (see decisions.md, "Runs, workers, registry").

    Lost when the heartbeat is older than LOST_AFTER_SECONDS and, on this host, the owning process
    is gone; on another host (or with no owner recorded) the stale heartbeat decides alone.
    """
    if heartbeat_at is not None and now - heartbeat_at <= timedelta(seconds=LOST_AFTER_SECONDS):
        return False
    alive = process_alive(host, pid, pid_start_time) if host and pid else None
    return alive is not True


def _read_proc_stat(pid: int) -> tuple[str, float] | None:
    """(state, start time in epoch seconds) from /proc/<pid>/stat, or None if pid does not exist."""
    try:
        with open(f"{_PROC}/{pid}/stat", encoding="ascii", errors="replace") as handle:
            text = handle.read()
    except (FileNotFoundError, ProcessLookupError, NotADirectoryError):
        return None
    # Field 2 (comm) is parenthesised and may itself contain spaces or ')'; fields after the last
    # ')' start at field 3 (state), so field 22 (starttime, in clock ticks since boot) is index 19.
    fields = text[text.rindex(")") + 2 :].split()
    ticks = int(fields[19])
    return fields[0], _boot_time() + ticks / os.sysconf("SC_CLK_TCK")


@functools.cache
def _boot_time() -> float:
    with open(f"{_PROC}/stat", encoding="ascii") as handle:
        for line in handle:
            if line.startswith("btime "):
                return float(line.split()[1])
    raise OSError("no btime line in /proc/stat")


def _pid_exists(pid: int) -> bool | None:
    if os.name == "nt":  # os.kill(pid, 0) would terminate the process on Windows
        try:
            import psutil  # type: ignore[import-not-found]
        except ImportError:
            return None
        return bool(psutil.pid_exists(pid))
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # exists, owned by someone else
    return True


def _start_time_from_ps(pid: int) -> float | None:
    """Portable fallback (macOS, BSD): `ps -o etime=` gives the elapsed time as [[dd-]hh:]mm:ss."""
    try:
        out = subprocess.run(
            ["ps", "-o", "etime=", "-p", str(pid)], capture_output=True, text=True, timeout=5
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    if not out:
        return None
    days, _, clock = out.rpartition("-")
    seconds = 0
    for part in clock.split(":"):
        seconds = seconds * 60 + int(part)
    seconds += int(days or 0) * 86400
    return time.time() - seconds
