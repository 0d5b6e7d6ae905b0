"""`igx ls`, `igx show`, `igx info`: read the registry (never import torch).

Everything shown comes from the registry or the environment (run names, errors, configuration,
IGX_HOME) and may contain "[...]": it goes into Rich escaped, so it prints as it is and is never
taken for markup; only the styling written here is markup.
"""

from __future__ import annotations

import platform
import sys
from importlib import metadata
from typing import Optional

import typer
from rich.markup import escape
from rich.table import Table

from igx.cli import output
from igx.cli.choices import complete_algorithm, complete_environment, complete_group, complete_run_id
from igx.cli.live import styled
from igx.cli.tags import fmt_tags
from igx.errors import ConfigError
from igx.runs.records import STATUSES


def open_registry_for_reading():
    from igx.runs.registry import Registry

    return Registry()


def ls_command(
    status: Optional[str] = typer.Option(None, "--status", help=f"Only runs with this status ({', '.join(STATUSES)})."),
    algo: Optional[str] = typer.Option(None, "--algo", autocompletion=complete_algorithm, help="Only runs of this algorithm."),
    env: Optional[str] = typer.Option(None, "--env", autocompletion=complete_environment, help="Only runs on this environment."),
    group: Optional[str] = typer.Option(None, "--group", autocompletion=complete_group,
                                        help="Only runs of this configuration group (its hash or a unique prefix)."),
    tags: Optional[list[str]] = typer.Option(None, "--tag", metavar="KEY=VALUE",
                                             help="Only runs tagged KEY=VALUE (`igx tag`); repeatable: all must hold."),
    limit: int = typer.Option(50, "--limit", help="Show at most N runs, most recent first."),
    show_all: bool = typer.Option(False, "--all", help="Show every run (no limit)."),
    as_json: bool = typer.Option(False, "--json", help="Print a JSON list of run objects (with their tags and notes)."),
    quiet: bool = typer.Option(False, "-q", "--quiet", help="Print run ids only, one per line."),
) -> None:
    """List runs: id, name, status, frames, last evaluation return, age, and their tags.

    Runs of one name (env, algo) but several configuration groups get a column per differing key."""
    if status is not None and status not in STATUSES:
        raise ConfigError(f"unknown status {status!r}; valid: {', '.join(STATUSES)}")
    if limit < 1 and not show_all:
        raise ConfigError(f"--limit must be at least 1, got {limit}")
    fmt = output.one_output_format({"--json": as_json, "--quiet": quiet})
    from igx.cli.choices import canonical_algo_filter, canonical_env_filter
    from igx.cli.tags import parse_tag_filters

    wanted_tags = parse_tag_filters(tags)
    selection = dict(status=status, algo=canonical_algo_filter(algo), env=canonical_env_filter(env),
                     tags=wanted_tags, limit=None if show_all else limit)
    registry = open_registry_for_reading()
    selection["group"] = registry.resolve_group(group) if group is not None else None
    matches_nothing = group is not None and selection["group"] is None
    if fmt == "--quiet":  # ids only: no run's configuration needs decoding (seconds on 100,000 runs)
        ids = [] if matches_nothing else registry.list_run_ids(**selection)
        sys.stdout.write("".join(f"{run_id}\n" for run_id in ids))
        return
    runs = [] if matches_nothing else registry.list_runs(**selection)
    if fmt == "--json":
        output.print_json(runs_json(registry, runs))
    elif not runs:
        filters = [("--status", status), ("--algo", algo), ("--env", env), ("--group", group), ("--tag", tags)]
        output.notice(output.no_runs_message(output.typed_filters(filters)))
    else:
        output.stdout.print(runs_table(runs, registry.tags_for([r.id for r in runs])))


def runs_json(registry, runs) -> list[dict]:
    ids = [r.id for r in runs]
    tags, notes = registry.tags_for(ids), registry.notes_for(ids)
    return [{**r.to_json(), "tags": tags[r.id], "notes": [n.to_json() for n in notes[r.id]]} for r in runs]


def runs_table(runs, tags: dict[str, dict] | None = None, width: int | None = None) -> Table:
    """The `igx ls` table; configuration keys that differ between groups of one name, and the
    tags, are columns only when there is something to show. In a narrow terminal the tags give
    way first, then the differing keys, the name last; nothing is cut, long cells wrap."""
    tags = tags or {}
    differing = output.differing_config_keys([((r.env, r.algo), r.group, r.config) for r in runs])
    tagged = any(tags.get(r.id) for r in runs)
    columns = ["id", "name", "status", *differing, "frames", "last eval", "age", *(["tags"] if tagged else [])]
    rows = [[run.id, run.name, run.status, *(output.fmt_config_value(run.config.get(key)) for key in differing),
             output.fmt_frames(run.frames, run.frames_total), output.fmt_return(run.last_eval_return),
             output.age(run.created_at), *([fmt_tags(tags.get(run.id, {}))] if tagged else [])] for run in runs]
    limits = output.squeezed_widths(columns, rows, width or output.stdout.width, narrowing_steps(columns, rows))
    table = Table(box=None, pad_edge=False)
    for index, column in enumerate(columns):
        left = column in ("id", "name", "status", "tags")
        table.add_column(escape(column), justify="left" if left else "right", overflow="fold",
                         max_width=limits.get(index), no_wrap=index not in limits)
    for row, run in zip(rows, runs):
        cells = [escape(cell) for cell in row]
        cells[columns.index("status")] = styled(run.status)
        table.add_row(*cells)
    return table


def narrowing_steps(columns: list[str], rows: list[list[str]]) -> list[tuple[int, int]]:
    """How `igx ls` gives way in a narrow terminal: first what wraps harmlessly (tags between
    tags, headers of differing keys and of `last eval` above their values), then tags folded,
    the name last; ids, statuses and values never."""
    def values(index):
        return [row[index] for row in rows]

    index_of = {column: index for index, column in enumerate(columns)}
    differing = [i for i, column in enumerate(columns) if i > index_of["status"] and i < index_of["frames"]]
    tags = [index_of["tags"]] if "tags" in index_of else []
    harmless = [*((i, output.longest_word(values(i))) for i in tags),
                *((i, max([*map(len, values(i)), min(len(columns[i]), HEADER_FOLDED)])) for i in differing),
                (index_of["last eval"], max(map(len, values(index_of["last eval"])), default=1))]
    return [*harmless, *((i, TAGS_FOLDED) for i in tags), (index_of["name"], NAME_FOLDED)]


HEADER_FOLDED = 8  # a differing key's name folds onto lines this long ("distill_" "fraction")
TAGS_FOLDED = 6  # tags matter least: they fold first, as far as this
NAME_FOLDED = 10  # the name folds only when nothing else can give way


def show_json(registry, run) -> dict:
    return {
        **run.to_json(),
        "config": run.config,
        "host": run.host,
        "pid": run.pid,
        "checkpoint": run.checkpoint,
        "checkpoint_sha256": run.checkpoint_sha256,
        "log_path": run.log_path,
        "error": run.error,
        "tags": registry.tags_for([run.id])[run.id],
        "notes": [note.to_json() for note in registry.notes_for([run.id])[run.id]],
        "events": [{"status": e.status, "at": output_iso(e.at), "message": e.message} for e in registry.events(run.id)],
        "evaluations": [e.to_json() for e in registry.evaluations(run.id)],
        "metrics": metric_summary(registry.metrics(run.id)),
    }


def metric_summary(rows: list[tuple[str, int, float]]) -> dict:
    """key -> {frames, last, min, max, updates, trend} over a run's training metrics (losses,
    episode statistics, the `diag/` diagnostics of igx.agents.diagnostics); `trend` is a sparkline
    of the metric over the run (see `sparkline`)."""
    summary: dict[str, dict] = {}
    series: dict[str, list[float]] = {}
    for key, frames, value in rows:  # ordered by key, then frames
        entry = summary.setdefault(key, {"frames": frames, "last": value, "min": value, "max": value, "updates": 0})
        entry.update(frames=frames, last=value, updates=entry["updates"] + 1)
        series.setdefault(key, []).append(value)
        if value == value:  # NaN is neither a minimum nor a maximum
            entry["min"] = value if entry["min"] != entry["min"] else min(entry["min"], value)
            entry["max"] = value if entry["max"] != entry["max"] else max(entry["max"], value)
    for key, values in series.items():
        summary[key]["trend"] = sparkline(values)
    return summary


SPARK_LEVELS = "▁▂▃▄▅▆▇█"


def sparkline(values: list[float], width: int = 8) -> str:
    """The run's course of one metric in `width` characters: the updates cut into `width`
    consecutive stretches (one character per update when there are fewer), each drawn at the
    height of its mean between the lowest and the highest stretch; NaN stretches are blank."""
    count = min(width, len(values))
    stretches = [values[len(values) * i // count:len(values) * (i + 1) // count] for i in range(count)]
    means = []
    for stretch in stretches:
        finite = [v for v in stretch if v == v and abs(v) != float("inf")]
        means.append(sum(finite) / len(finite) if finite else None)
    known = [m for m in means if m is not None]
    if not known:
        return " " * count
    low, high = min(known), max(known)
    top = len(SPARK_LEVELS) - 1
    return "".join(" " if m is None else SPARK_LEVELS[round((m - low) / (high - low) * top) if high > low else top // 2]
                   for m in means)


def output_iso(moment):
    from igx.runs.records import iso_utc

    return iso_utc(moment)


def show_command(
    run_id: str = typer.Argument(..., autocompletion=complete_run_id, help="Run id or unique prefix."),
    metric: Optional[str] = typer.Option(None, "--metric", help="Print this training metric's every update (frames, value), e.g. explorer/diag/approx_kl."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
    as_toml: bool = typer.Option(False, "--toml", help="Print its resolved configuration as a sweep file (`igx run --config FILE` queues it again)."),
) -> None:
    """Show one run: resolved config, tags and notes, status history, process, checkpoint, log,
    evaluations and its training metrics (losses, episode statistics, per-update diagnostics such
    as PPO's approximate KL, clip fraction, gradient norm, ELF's gate share and switching horizon)."""
    registry = open_registry_for_reading()
    run = registry.get(run_id)
    if as_toml:
        from igx.cli.sweepfile import print_run_toml

        print_run_toml(run, metric=metric, as_json=as_json)
        return
    if metric is not None:
        print_metric_series(registry, run, metric, as_json)
        return
    data = show_json(registry, run)
    if as_json:
        output.print_json(data)
        return
    console = output.stdout
    console.print(f"[bold]{escape(run.name)}[/bold]  id {escape(run.id)}  group {escape(run.group)}"
                  f"  status {styled(run.status)}")
    console.print(f"frames {run.frames}/{run.frames_total}   attempts {run.attempts}"
                  f"   host {escape(run.host or '-')}   pid {run.pid or '-'}")
    console.print(f"checkpoint {run.checkpoint or '-'}", highlight=False, markup=False)
    console.print(f"log        {run.log_path or '-'}", highlight=False, markup=False)
    if run.error:
        console.print(f"[red]error[/red] {escape(run.error.strip())}", highlight=False)
    console.print(f"tags       {fmt_tags(data['tags']) or '-'}", highlight=False, markup=False)
    if data["notes"]:
        console.print(notes_table(data["notes"]))
    console.print(key_value_table("config", run.config))
    events = folding_table("status", "at", "message", title="history")
    for event in data["events"]:
        events.add_row(styled(event["status"]), event["at"] or "-", escape(event["message"] or ""))
    console.print(events)
    console.print(evaluations_table(data["evaluations"]))
    console.print(metrics_table(data["metrics"]))


def notes_table(notes: list[dict]) -> Table:
    table = folding_table("at", "note", title=f"notes ({len(notes)})")
    for note in notes:
        table.add_row(note["at"], escape(note["text"]))
    return table


def metrics_table(summary: dict) -> Table | str:
    if not summary:
        return "no training metrics yet"
    table = folding_table("metric", "last", "trend", "min", "max", "at frames", title=f"training metrics ({len(summary)})")
    for key in sorted(summary):
        entry = summary[key]
        table.add_row(escape(key), f"{entry['last']:.4g}", entry["trend"],
                      *(f"{entry[k]:.4g}" for k in ("min", "max")), str(entry["frames"]))
    return table


def print_metric_series(registry, run, metric: str, as_json: bool) -> None:
    """One metric's every recorded update; an unknown key names the keys the run has."""
    rows = registry.metrics(run.id, metric)
    if not rows:
        known = sorted({key for key, _, _ in registry.metrics(run.id)})
        raise ConfigError(f"run {run.name} has no metric {metric!r}; its metrics: {', '.join(known) or 'none yet'}")
    if as_json:
        output.print_json({"run": run.id, "metric": metric, "points": [[frames, value] for _, frames, value in rows]})
        return
    table = Table("frames", metric, title=f"{run.name}: {metric}", title_justify="left", box=None)
    for _, frames, value in rows:
        table.add_row(str(frames), f"{value:.6g}")
    output.stdout.print(table)


def folding_table(*columns: str, title: str) -> Table:
    """A plain table whose long cells (paths, metric keys, messages) wrap, or fold where they have
    no spaces, in a narrow terminal: never cut short."""
    table = Table(title=title, title_justify="left", box=None)
    for column in columns:
        table.add_column(column, overflow="fold")
    return table


def key_value_table(title: str, values: dict) -> Table:
    table = folding_table("key", "value", title=title)
    for key in sorted(values):
        table.add_row(escape(str(key)), escape(str(values[key])))
    return table


def evaluations_table(rows: list[dict], max_rows: int = 20) -> Table | str:
    if not rows:
        return "no evaluations yet"
    step = max(1, -(-len(rows) // max_rows))
    shown = rows[::step] if rows[-1] in rows[::step] else rows[::step] + [rows[-1]]
    table = Table("frames", "return", "std", "length", "success", title=f"evaluations ({len(rows)})",
                  title_justify="left", box=None)
    for row in shown:
        table.add_row(str(row["frames"]), f"{row['return_mean']:.3f}", f"{row['return_std']:.3f}",
                      f"{row['episode_length_mean']:.1f}", f"{row['success_rate']:.3f}")
    return table


def package_version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "not installed"


def info_command(as_json: bool = typer.Option(False, "--json", help="Print a JSON object.")) -> None:
    """Print the resolved data directory, database URL (without its password) and versions."""
    from igx import __version__
    from igx.runs import paths
    from igx.runs.db_urls import registry_url

    url = paths.database_url()
    registry_url(url)  # a URL no command can use is a configuration error here too (exit 2)
    data = {
        "igx": __version__,
        "igx_home": str(paths.igx_home()),
        "database_url": paths.hide_passwords(url),
        "storage": str(paths.storage_root()),
        "python": platform.python_version(),
        **{name: package_version(name) for name in ("torch", "gymnasium", "minigrid", "sqlalchemy", "typer", "numpy")},
    }
    try:
        data["runs"] = len(open_registry_for_reading().list_runs(limit=None))
    except Exception as exc:  # info must still print what it resolved when the registry is unusable
        data["runs"] = None
        data["registry_error"] = paths.hide_passwords(str(exc))
    if as_json:
        output.print_json(data)
        return
    output.stdout.print(key_value_table("igx info", data))
