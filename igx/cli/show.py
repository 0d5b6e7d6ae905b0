"""`igx show`: one run in full (configuration, tags and notes, status history, process,
checkpoint, log, evaluations, training metrics with their sparklines), as tables, JSON, a sweep
file, or one metric's every update. Never imports torch.

Everything shown comes from the registry (run names, errors, configuration) and may contain
"[...]": it goes into Rich escaped, so it prints as it is and is never taken for markup; only the
styling written here is markup.
"""

from __future__ import annotations

from typing import Optional

import typer
from rich.markup import escape
from rich.table import Table

from igx.cli import output
from igx.cli.choices import complete_run_id
from igx.cli.listing import open_registry_for_reading
from igx.cli.live import styled
from igx.cli.tags import fmt_tags
from igx.errors import ConfigError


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
