"""Rendering shared by the commands: results on stdout, progress and errors on stderr.

Rich honours NO_COLOR itself; JSON output is plain text so scripts can parse it.
"""

from __future__ import annotations

import json
import sys
from datetime import datetime, timezone

from rich.console import Console
from rich.markup import escape

from igx.errors import ConfigError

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


def one_output_format(flags: dict[str, bool]) -> str | None:
    """The one output flag given ("--json"), None for none; every command refuses several at once
    the same way, rather than silently picking one."""
    chosen = [name for name, given in flags.items() if given]
    if len(chosen) > 1:
        raise ConfigError(f"choose one output format, not {' and '.join(chosen)}")
    return chosen[0] if chosen else None


NO_RUNS_YET = "no runs yet (start one with `igx run --algo ppo --env late_explore`)"


def typed_filters(options: list[tuple[str, object]]) -> list[str]:
    """The filters a person gave, as typed: [("--group", "abc"), ("--tag", ["a=1"])] ->
    ["--group abc", "--tag a=1"]; options not given (None, []) are left out."""
    shown = []
    for option, value in options:
        for one in value if isinstance(value, (list, tuple)) else [value]:
            if one is not None:
                text = str(one)
                shown.append(f"{option} {text!r}" if not text or any(c.isspace() for c in text) else f"{option} {text}")
    return shown


def no_runs_message(filters: list[str]) -> str:
    """What a listing that found nothing says: which filters matched nothing, or how to start."""
    return f"no runs match {' '.join(filters)}" if filters else NO_RUNS_YET


# Identify runs already; the group hash excludes the seed, so it never tells groups apart.
NOT_DIFFERING = ("algo", "env", "seed")


def differing_config_keys(groups: list[tuple[tuple[str, str], str, dict]]) -> list[str]:
    """Configuration keys whose values differ between groups that share a name: `groups` holds
    (env, algo), group hash and configuration of what is on screen. Runs of different algorithms
    or environments differ by name already, so only groups of one (env, algo) are compared."""
    by_name: dict[tuple[str, str], dict[str, dict]] = {}
    for name, group, config in groups:
        by_name.setdefault(name, {})[group] = config
    keys: set[str] = set()
    for configs in by_name.values():
        if len(configs) < 2:
            continue
        for key in set().union(*configs.values()) - set(NOT_DIFFERING):
            if len({json.dumps(config.get(key), sort_keys=True, default=str) for config in configs.values()}) > 1:
                keys.add(key)
    return sorted(keys)


def fmt_config_value(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def squeezed_widths(columns: list[str], rows: list[list[str]], width: int, steps: list[tuple[int, int]],
                    gap: int = 2) -> dict[int, int]:
    """Column index -> most characters it may take so that the table fits `width`. `steps` say
    which column gives way first and how far: (index, floor) in order, each narrowing its column
    to no less than `floor` until the table fits. Rich by itself narrows every wrapping column
    alike, which folds an id as soon as a long tag needs room; this lets the least important
    cells wrap first and what matters most last."""
    current = [max([len(header), *(len(line) for row in rows for line in row[index].splitlines())])
               for index, header in enumerate(columns)]
    excess = sum(current) + gap * (len(columns) - 1) - width
    limits: dict[int, int] = {}
    for index, floor in steps:
        given = min(excess, max(0, current[index] - floor))
        if given > 0:
            current[index] -= given
            limits[index] = current[index]
            excess -= given
    return limits


def longest_word(texts) -> int:
    return max((len(word) for text in texts for word in text.split()), default=1)


def show_flags_without_a_type() -> None:
    """Typer's Rich help prints a `<bool>` type beside every on/off flag (`--json <bool>`), as
    if it took a value; a flag takes none, so igx shows no type for flags, app-wide."""
    from typer.core import TyperOption

    original = TyperOption.display_type_rich
    if getattr(original, "igx_flags_untyped", False):
        return

    def display_type_rich(self, ctx):
        return None if self.is_flag and not self.count else original(self, ctx)

    display_type_rich.igx_flags_untyped = True
    TyperOption.display_type_rich = display_type_rich
