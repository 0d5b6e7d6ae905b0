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
from igx.cli.live import styled
from igx.errors import ConfigError
from igx.runs.records import STATUSES


def open_registry_for_reading():
    from igx.runs.registry import Registry

    return Registry()


def ls_command(
    status: Optional[str] = typer.Option(None, "--status", help=f"Only runs with this status ({', '.join(STATUSES)})."),
    algo: Optional[str] = typer.Option(None, "--algo", help="Only runs of this algorithm."),
    env: Optional[str] = typer.Option(None, "--env", help="Only runs on this environment."),
    group: Optional[str] = typer.Option(None, "--group", help="Only runs of this configuration group (hash)."),
    limit: int = typer.Option(50, "--limit", help="Show at most N runs, most recent first."),
    show_all: bool = typer.Option(False, "--all", help="Show every run (no limit)."),
    as_json: bool = typer.Option(False, "--json", help="Print a JSON list of run objects."),
    quiet: bool = typer.Option(False, "-q", "--quiet", help="Print run ids only, one per line."),
) -> None:
    """List runs: id, name, status, frames, last evaluation return, age."""
    if status is not None and status not in STATUSES:
        raise ConfigError(f"unknown status {status!r}; valid: {', '.join(STATUSES)}")
    if limit < 1 and not show_all:
        raise ConfigError(f"--limit must be at least 1, got {limit}")
    from igx.cli.choices import canonical_algo_filter, canonical_env_filter

    registry = open_registry_for_reading()
    selection = dict(status=status, algo=canonical_algo_filter(algo), env=canonical_env_filter(env), group=group,
                     limit=None if show_all else limit)
    if quiet:  # ids only: no run's configuration needs decoding (seconds on 100,000 runs)
        sys.stdout.write("".join(f"{run_id}\n" for run_id in registry.list_run_ids(**selection)))
        return
    runs = registry.list_runs(**selection)
    if as_json:
        output.print_json([r.to_json() for r in runs])
    else:
        output.stdout.print(runs_table(runs))


def runs_table(runs) -> Table | str:
    if not runs:
        return "no runs (start one with `igx run --algo ppo --env late_explore`)"
    table = Table(box=None, pad_edge=False)
    for column in ("id", "name", "status", "frames", "last eval", "age"):
        table.add_column(column, justify="right" if column in ("frames", "last eval", "age") else "left")
    for run in runs:
        table.add_row(escape(run.id), escape(run.name), styled(run.status), output.fmt_frames(run.frames, run.frames_total),
                      output.fmt_return(run.last_eval_return), output.age(run.created_at))
    return table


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
        "events": [{"status": e.status, "at": output_iso(e.at), "message": e.message} for e in registry.events(run.id)],
        "evaluations": [e.to_json() for e in registry.evaluations(run.id)],
        "metrics": metric_summary(registry.metrics(run.id)),
    }


def metric_summary(rows: list[tuple[str, int, float]]) -> dict:
    """key -> {frames, last, min, max, updates} over a run's training metrics (losses, episode
    statistics, the `diag/` diagnostics of igx.agents.diagnostics)."""
    summary: dict[str, dict] = {}
    for key, frames, value in rows:  # ordered by key, then frames
        entry = summary.setdefault(key, {"frames": frames, "last": value, "min": value, "max": value, "updates": 0})
        entry.update(frames=frames, last=value, updates=entry["updates"] + 1)
        if value == value:  # NaN is neither a minimum nor a maximum
            entry["min"] = value if entry["min"] != entry["min"] else min(entry["min"], value)
            entry["max"] = value if entry["max"] != entry["max"] else max(entry["max"], value)
    return summary


def output_iso(moment):
    from igx.runs.records import iso_utc

    return iso_utc(moment)


def show_command(
    run_id: str = typer.Argument(..., help="Run id or unique prefix."),
    metric: Optional[str] = typer.Option(None, "--metric", help="Print this training metric's every update (frames, value), e.g. explorer/diag/approx_kl."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Show one run: resolved config, status history, process, checkpoint, log, evaluations and
    its training metrics (losses, episode statistics, per-update diagnostics such as PPO's
    approximate KL, clip fraction, gradient norm, ELF's gate share and switching horizon)."""
    registry = open_registry_for_reading()
    run = registry.get(run_id)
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
    console.print(key_value_table("config", run.config))
    events = Table("status", "at", "message", title="history", title_justify="left", box=None)
    for event in data["events"]:
        events.add_row(styled(event["status"]), event["at"] or "-", escape(event["message"] or ""))
    console.print(events)
    console.print(evaluations_table(data["evaluations"]))
    console.print(metrics_table(data["metrics"]))


def metrics_table(summary: dict) -> Table | str:
    if not summary:
        return "no training metrics yet"
    table = Table("metric", "last", "min", "max", "at frames", title=f"training metrics ({len(summary)})",
                  title_justify="left", box=None)
    for key in sorted(summary):
        entry = summary[key]
        table.add_row(escape(key), *(f"{entry[k]:.4g}" for k in ("last", "min", "max")), str(entry["frames"]))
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


def key_value_table(title: str, values: dict) -> Table:
    table = Table("key", "value", title=title, title_justify="left", box=None)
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
    from igx.runs.db import registry_url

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
