"""Rendering shared by the commands: results on stdout, progress and errors on stderr.

Rich honours NO_COLOR itself; JSON output is plain text so scripts can parse it.
"""

from __future__ import annotations

import json
import sys
from datetime import datetime, timezone

from rich.console import Console
from rich.markup import escape

# Piped output (files, scripts, CI logs) gets wide tables instead of 80 truncated columns.
PIPED_WIDTH = 200
stdout = Console(soft_wrap=True, width=None if sys.stdout.isatty() else PIPED_WIDTH)
stderr = Console(stderr=True, soft_wrap=True, width=None if sys.stderr.isatty() else PIPED_WIDTH)


def print_json(value) -> None:
    sys.stdout.write(json.dumps(value, indent=2, sort_keys=False, default=str) + "\n")


def printable(text: str) -> str:
    """What a notice or an error may show of `text`: no URL password (a driver's message may
    quote the registry URL), and Rich markup in it shown literally, not interpreted."""
    from igx.runs.paths import hide_passwords

    return escape(hide_passwords(text))


def one_line(text: str) -> str:
    """An error is one line: a driver's multi-line message (libpq adds hints) is joined up."""
    return " ".join(part.strip() for part in text.splitlines() if part.strip())


def notice(message: str) -> None:
    stderr.print(f"[dim]igx:[/dim] {printable(message)}", highlight=False)


def error(message: str) -> None:
    stderr.print(f"[bold red]error:[/bold red] {printable(one_line(message))}", highlight=False, markup=True)


def age(moment: datetime | None, now: datetime | None = None) -> str:
    if moment is None:
        return "-"
    seconds = ((now or datetime.now(timezone.utc)) - moment).total_seconds()
    for unit, size in (("d", 86400), ("h", 3600), ("m", 60)):
        if seconds >= size:
            return f"{int(seconds // size)}{unit}"
    return f"{int(max(seconds, 0))}s"


def fmt_return(value: float | None) -> str:
    return "-" if value is None else f"{value:.3f}"


def fmt_frames(done: int, total: int) -> str:
    return f"{human(done)}/{human(total)}"


def human(count: int) -> str:
    for suffix, size in (("M", 1 << 20), ("k", 1 << 10)):
        if count >= size and count % (size // 16 or 1) == 0:
            value = count / size
            return f"{value:.0f}{suffix}" if value.is_integer() else f"{value:.2f}{suffix}"
    return str(count)


def fmt_duration(seconds: float | None) -> str:
    if seconds is None or seconds != seconds or seconds == float("inf"):
        return "-"
    seconds = int(seconds)
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}" if hours else f"{minutes}:{secs:02d}"
