"""Is the process that owns a running run still there, and is its training still moving?

A pid alone is not an identity: pids are reused, so a run records (host, pid, process start time)
and a process counts as the owner only while all three match. A host name is not an identity
either (containers share names, and a pid means something only inside its pid namespace), so the
owner also records the kernel's boot id and its pid namespace: where all of them match ours we
are on the owner's host, and a dead owner there is definitive (the run is lost at once). Anywhere
else the answer is "cannot know" and the heartbeat's age decides alone.

A live owner can still be stuck (a deadlock, SIGSTOP): its heartbeat thread may keep beating while
its frames stop moving. The heartbeat records when progress last moved; a run whose progress is
older than its stall limit reads `stalled`.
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
# A run is stalled when its progress has not moved for max(STALL_MIN_SECONDS, STALL_FACTOR x the
# longest gap between progress steps its worker has seen): generous, since an evaluation or a
# ViZDoom update can take minutes. IGX_STALLED_AFTER (seconds) replaces the limit when set.
STALL_MIN_SECONDS = 600.0
STALL_FACTOR = 10.0
STALLED_AFTER_ENV = "IGX_STALLED_AFTER"

# Linux derives a start time from the boot time, which some kernels report with a second of jitter
# between reads; a reused pid would have to be reused within this window to fool the check.
START_TIME_TOLERANCE_SECONDS = 2.0

_PROC = "/proc"


@functools.cache
def current_host() -> str:
    return socket.gethostname()


@functools.cache
def current_boot_id() -> str | None:
    """The kernel's boot id: differs after a reboot, and between machines that share a host name."""
    try:
        with open(f"{_PROC}/sys/kernel/random/boot_id", encoding="ascii") as handle:
            return handle.read().strip() or None
    except OSError:
        return None


@functools.cache
def current_pid_namespace() -> str | None:
    """This process's pid namespace (`pid:[4026531836]`): a pid names a process only inside it."""
    try:
        return os.readlink(f"{_PROC}/self/ns/pid")
    except OSError:
        return None


def owner_is_here(host: str | None, boot_id: str | None, pid_namespace: str | None) -> bool:
    """Whether a run's recorded owner lives on this host, in this pid namespace, since this boot:
    only then can its pid be checked for certain."""
    here = (current_host(), current_boot_id(), current_pid_namespace())
    return None not in here and (host, boot_id, pid_namespace) == here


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
    boot_id: str | None = None,
    pid_namespace: str | None = None,
) -> bool:
    """The `lost` rule for a running run (docs/decisions.md "Heartbeats, lost and stalled runs").

    On the owner's host (same host name, boot id and pid namespace) the owning process decides at
    once: gone means lost, whatever the heartbeat says. Elsewhere a heartbeat older than
    LOST_AFTER_SECONDS means lost, except that a row recorded without a boot id (an older igx)
    whose host name is ours keeps the old check: its pid, if alive, keeps it running.
    """
    if pid and owner_is_here(host, boot_id, pid_namespace):
        return process_alive(host, pid, pid_start_time) is False
    if heartbeat_at is not None and now - heartbeat_at <= timedelta(seconds=LOST_AFTER_SECONDS):
        return False
    legacy_here = boot_id is None and host and pid
    alive = process_alive(host, pid, pid_start_time) if legacy_here else None
    return alive is not True


def stall_limit_seconds(recorded: float | None) -> float:
    """How long a running run's progress may stand still before it reads `stalled`."""
    override = os.environ.get(STALLED_AFTER_ENV)
    if override:
        try:
            return max(0.0, float(override))
        except ValueError:
            pass  # a bad value is reported by the CLI (igx ls); readers fall back to the default
    return max(STALL_MIN_SECONDS, recorded or 0.0)


def progress_is_stalled(progress_at: datetime | None, stall_after: float | None, now: datetime) -> bool:
    """Whether a live run's frames have stood still for longer than its stall limit."""
    if progress_at is None:
        return False
    return (now - progress_at).total_seconds() > stall_limit_seconds(stall_after)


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
