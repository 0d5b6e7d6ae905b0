"""`igx export curves|bundle|tensorboard|mlflow` and `igx import`: the registry's runs, written out.

Every export selects runs as `igx ls` does (--status, --algo, --env, --group, --tag), optionally
narrowed to the run ids given; a selection that matches nothing says so and writes nothing, as
`igx ls` and `igx compare` do (exit 0). The work is igx.export's; this module parses and reports.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Optional

import typer

from igx.cli import output
from igx.cli.run_options import help_paragraphs
from igx.cli.choices import complete_algorithm, complete_environment, complete_group, complete_run_id
from igx.errors import ConfigError
from igx.runs.records import STATUSES

IN_PROGRESS = ("queued", "running", "stalled")  # --follow waits while a selected run is one of these
EXIT_INTERRUPTED = 130

IDS_ARGUMENT = typer.Argument(None, autocompletion=complete_run_id, help="Only these runs (ids or unique prefixes).")
STATUS_OPTION = typer.Option(None, "--status", help=f"Only runs with this status ({', '.join(STATUSES)}).")
ALGO_OPTION = typer.Option(None, "--algo", autocompletion=complete_algorithm, help="Only runs of this algorithm.")
ENV_OPTION = typer.Option(None, "--env", autocompletion=complete_environment, help="Only runs on this environment.")
GROUP_OPTION = typer.Option(None, "--group", autocompletion=complete_group,
                            help="Only runs of this configuration group (its hash or a unique prefix).")
TAG_OPTION = typer.Option(None, "--tag", metavar="KEY=VALUE", help="Only runs tagged KEY=VALUE; repeatable: all must hold.")

export_app = typer.Typer(
    help="Write runs out: tidy curves (CSV/Parquet), a bundle another registry imports, TensorBoard, MLflow.",
    no_args_is_help=True,
)


def select_runs(registry, ids, status, algo, env, group, tags) -> list:
    """The runs `igx ls` would list for these filters (all of them, no limit), narrowed to `ids`
    when given, in (env, algo, group, seed) order; [] after saying so when none match."""
    found = matching_runs(registry, ids, status, algo, env, group, tags)
    if not found:
        filters = [("--status", status), ("--algo", algo), ("--env", env), ("--group", group), ("--tag", tags)]
        shown = output.typed_filters(filters) + (["ids " + " ".join(ids)] if ids else [])
        output.notice(f"{output.no_runs_message(shown)}: nothing exported")
    return found


def matching_runs(registry, ids, status, algo, env, group, tags) -> list:
    if status is not None and status not in STATUSES:
        raise ConfigError(f"unknown status {status!r}; valid: {', '.join(STATUSES)}")
    from igx.cli.choices import canonical_algo_filter, canonical_env_filter
    from igx.cli.tags import parse_tag_filters

    selection = dict(status=status, algo=canonical_algo_filter(algo), env=canonical_env_filter(env),
                     tags=parse_tag_filters(tags), limit=None)
    wanted = set(registry.resolve_ids(list(ids))) if ids else None
    selection["group"] = registry.resolve_group(group) if group is not None else None
    found = [] if group is not None and selection["group"] is None else registry.list_runs(**selection)
    found = [run for run in found if wanted is None or run.id in wanted]
    return sorted(found, key=_export_order)


def _export_order(run) -> tuple:
    return run.env, run.algo, run.group, run.seed, run.id


def _open_for_reading():
    from igx.cli.listing import open_registry_for_reading

    return open_registry_for_reading()


@export_app.command("curves")
def curves_command(
    file: Path = typer.Argument(..., help="The table to write: FILE.csv or FILE.parquet (Parquet needs igx\\[parquet])."),
    ids: Optional[list[str]] = IDS_ARGUMENT,
    status: Optional[str] = STATUS_OPTION, algo: Optional[str] = ALGO_OPTION, env: Optional[str] = ENV_OPTION,
    group: Optional[str] = GROUP_OPTION, tags: Optional[list[str]] = TAG_OPTION,
    training_metrics: bool = typer.Option(False, "--metrics",
                                          help="Write the training metrics instead: run_id, key, frames, value."),
) -> None:
    """Write the evaluation curves of the selected runs as one tidy CSV or Parquet table.

    One row per evaluation point: run_id, group, algo, env, seed, frames, return_mean, return_std,
    episode_length_mean, success_rate, episodes, then config.KEY for each configuration key whose
    value differs between the selected groups (empty where a group lacks the key), then tag.KEY for
    each `igx tag` key of the selected runs (empty where a run lacks it).

    With --metrics: every training metric row instead (losses, episode statistics, diagnostics),
    as run_id, key, frames, value."""
    from igx.export import curves

    fmt = curves.file_format(file)
    registry = _open_for_reading()
    runs = select_runs(registry, ids, status, algo, env, group, tags)
    if not runs:
        return
    if training_metrics:
        count = curves.write_table(file, fmt, list(curves.METRIC_COLUMNS), curves.metric_rows(registry, runs))
        output.notice(f"wrote {count} training-metric rows of {len(runs)} runs to {file}")
        return
    keys = curves.differing_config_keys(runs)
    tags = registry.tags_for([run.id for run in runs])
    columns = curves.curve_columns(keys, curves.tag_keys(tags))
    count = curves.write_table(file, fmt, columns, curves.curve_rows(registry, runs, keys, tags))
    output.notice(f"wrote {count} evaluation points of {len(runs)} runs to {file}"
                  + (f" (configuration columns: {', '.join(keys)})" if keys else ""))


@export_app.command("bundle")
def bundle_command(
    file: Path = typer.Argument(..., help="The bundle to write (a zip file; replaced once complete)."),
    ids: Optional[list[str]] = IDS_ARGUMENT,
    status: Optional[str] = STATUS_OPTION, algo: Optional[str] = ALGO_OPTION, env: Optional[str] = ENV_OPTION,
    group: Optional[str] = GROUP_OPTION, tags: Optional[list[str]] = TAG_OPTION,
    checkpoints: bool = typer.Option(False, "--checkpoints", help="Also carry each run's recorded checkpoint file."),
    with_metrics: bool = typer.Option(True, "--metrics/--no-metrics",
                                      help="--no-metrics leaves the training metrics out (losses, episode statistics:"
                                           " most of a bundle's size); the evaluations that `igx compare` reads"
                                           " still travel, and a later bundle with metrics adds them."),
) -> None:
    """Write the selected runs to a bundle that `igx import FILE` reads into another registry.

    It carries each run's configuration, status history, evaluations, training metrics (unless
    --no-metrics), tags and notes, and with --checkpoints its recorded checkpoint; the other registry may be SQLite or
    PostgreSQL. Merging the registries of several machines: export a bundle on each, import them
    all into one. The bundle is a zip of manifest.json (format igx-bundle, version 1) and JSON-lines
    tables, one per registry table (README, "Exports and imports"). Runs keep their ids."""
    from igx.export.bundle import write_bundle

    registry = _open_for_reading()
    runs = select_runs(registry, ids, status, algo, env, group, tags)
    if not runs:
        return
    counts = write_bundle(registry, [run.id for run in runs], file, with_checkpoints=checkpoints,
                          with_metrics=with_metrics)
    for problem in counts.missing_checkpoints:
        output.notice(f"checkpoint not carried: {problem}")
    rows = counts.rows
    output.notice(f"wrote {rows['runs']} runs ({rows['evaluations']} evaluation points, {rows['metrics']} metric rows,"
                  f" {rows['events']} events" + (f", {counts.checkpoints} checkpoints" if checkpoints else "")
                  + f") to {file}")


def import_command(
    file: Path = typer.Argument(..., help="A bundle written by `igx export bundle`."),
    storage: Optional[Path] = typer.Option(None, "--storage", help="Where the bundle's checkpoints go, <PATH>/<run id>/"
                                           " (default $IGX_STORAGE, else $IGX_HOME/runs)."),
    as_json: bool = typer.Option(False, "--json", help="Print the ids created, extended and unchanged as JSON."),
) -> None:
    """Import a bundle (`igx export bundle`) into this registry; the runs keep their ids.

    The registry is IGX_HOME's, or IGX_DATABASE_URL's. Importing is all or nothing and idempotent:
    a run already here is left as it is, or gets the points it lacks when the bundle holds newer
    results for it; importing the same bundle again changes nothing. A run whose definition or
    points differ from this registry's (same id), a second run of a (group, seed) already held
    here, or a newer bundle for a run being trained here is a conflict: one line names it and
    nothing is imported.

    A run that was running (or lost) in its source arrives without its worker: `interrupted` when
    its checkpoint came along (--checkpoints at export; `igx resume ID` continues it here), else
    `lost` with no checkpoint (`igx resume ID` trains it again from the start). Either way no
    worker here owns it and none takes it until asked; its history says where it came from.
    Tags this registry already has on a run keep their values here."""
    from igx.export.importing import import_bundle
    from igx.runs import storage as storage_roots
    from igx.runs.registry import Registry

    registry = Registry()
    result = import_bundle(registry, file, storage_roots.resolve(storage))
    report = result.report
    if as_json:
        output.print_json({"created": report.created, "extended": report.extended, "unchanged": report.unchanged,
                           "checkpoints": [str(path) for path in result.checkpoints_placed]})
    total = len(report.created) + len(report.extended) + len(report.unchanged)
    output.notice(f"imported {total} runs from {file}: {len(report.created)} new, {len(report.extended)} with newer"
                  f" results, {len(report.unchanged)} already here" + (f"; {len(result.checkpoints_placed)} checkpoints"
                                                                      " placed" if result.checkpoints_placed else ""))
    for run_id, key in report.tags_kept:
        output.notice(f"run {run_id}: kept this registry's value of tag {key!r} (the bundle has another)")


@export_app.command("tensorboard")
def tensorboard_command(
    folder: Path = typer.Argument(..., help="TensorBoard's log directory (`tensorboard --logdir DIR`)."),
    ids: Optional[list[str]] = IDS_ARGUMENT,
    status: Optional[str] = STATUS_OPTION, algo: Optional[str] = ALGO_OPTION, env: Optional[str] = ENV_OPTION,
    group: Optional[str] = GROUP_OPTION, tags: Optional[list[str]] = TAG_OPTION,
    follow: bool = typer.Option(False, "--follow",
                                help="Keep exporting every --every seconds until no selected run is queued or running."),
    every: float = typer.Option(5.0, "--every", help="Seconds between exports with --follow."),
) -> None:
    """Write the selected runs as TensorBoard runs, one per igx run.

    Each is DIR/{env}/{algo}/{group}/s{seed}: the evaluation curve (eval/return_mean,
    eval/success_rate, eval/episode_length_mean) and every training metric, step = frames, and the
    configuration as hparams (a group's seeds form one session group).

    Incremental: each run folder's .igx-export.json records the last frames written per tag, so
    exporting again adds only new points. Needs igx\\[tensorboard]."""
    from igx.export import tensorboard

    tensorboard.require_tensorboard()
    if every <= 0:
        raise ConfigError(f"--every must be more than 0 seconds, got {every}")
    registry = _open_for_reading()

    def export(runs) -> int:
        from igx.report.frame import evaluations_of

        points = evaluations_of(registry, [run.id for run in runs])
        return sum(tensorboard.export_run(registry, run, folder, points[run.id]) for run in runs)

    _export_passes(registry, export, folder, follow, every, (ids, status, algo, env, group, tags))


@export_app.command("mlflow")
def mlflow_command(
    ids: Optional[list[str]] = IDS_ARGUMENT,
    status: Optional[str] = STATUS_OPTION, algo: Optional[str] = ALGO_OPTION, env: Optional[str] = ENV_OPTION,
    group: Optional[str] = GROUP_OPTION, tags: Optional[list[str]] = TAG_OPTION,
    tracking_uri: Optional[str] = typer.Option(None, "--tracking-uri", envvar="MLFLOW_TRACKING_URI",
                                               help="The MLflow tracking store (default sqlite:///$IGX_HOME/mlflow/mlflow.db)."),
    experiment: str = typer.Option("igx", "--experiment", help="The MLflow experiment the runs go to."),
) -> None:
    """Write the selected runs to an MLflow tracking store, one MLflow run per igx run.

    Params = the resolved configuration, metrics = the evaluation curve and every training metric
    with step = frames, tags igx.id, igx.group, igx.algo, igx.env, igx.seed, igx.status; the MLflow
    run's status follows the igx run's.

    Idempotent: the MLflow run is found again by its igx.id tag and updated, adding only points it
    lacks (its igx.exported tag records them). Needs igx\\[mlflow]; `mlflow ui --backend-store-uri URI`
    shows the result."""
    from igx.export import mlflow as exporter
    from igx.runs import paths

    store = paths.igx_home() / "mlflow"  # the default store and its artifacts live here
    exporter.require_mlflow(tracking_uri or exporter.default_tracking_uri(store))
    artifacts = None
    if tracking_uri is None:
        paths.ensure_dir(store, what="the MLflow store's directory")
        tracking_uri, artifacts = exporter.default_tracking_uri(store), str(store / "artifacts")
    registry = _open_for_reading()
    runs = select_runs(registry, ids, status, algo, env, group, tags)
    if not runs:
        return
    from igx.report.frame import evaluations_of

    client, target = exporter.open_store(tracking_uri, experiment, artifacts)
    existing = exporter.runs_by_igx_id(client, target)
    points = evaluations_of(registry, [run.id for run in runs])
    logged = sum(exporter.export_run(client, target, registry, run, points[run.id], existing.get(run.id)) for run in runs)
    output.notice(f"exported {len(runs)} runs to MLflow experiment {experiment!r} at {tracking_uri}: {logged} new points")


def _export_passes(registry, export, folder: Path, follow: bool, every: float, filters) -> None:
    """One export, or with `follow` one every `every` seconds until no selected run is in progress.
    A run once selected stays selected (a --status filter it leaves must not cut its last points)."""
    chosen: dict[str, None] = {}
    try:
        while True:
            runs = select_runs(registry, *filters) if not chosen else _still_selected(registry, chosen, filters)
            if not runs:
                return
            chosen.update(dict.fromkeys(run.id for run in runs))
            written = export(runs)
            output.notice(f"exported {len(runs)} runs to {folder}: {written} new points")
            if not follow or not any(run.status in IN_PROGRESS for run in runs):
                return
            time.sleep(every)
    except KeyboardInterrupt:
        output.notice("stopped following; what was exported is kept")
        raise typer.Exit(EXIT_INTERRUPTED) from None


def _still_selected(registry, chosen: dict, filters) -> list:
    from igx.errors import UnknownRun

    current = matching_runs(registry, *filters)
    known = {run.id for run in current}
    for run_id in chosen:
        if run_id not in known:
            try:
                current.append(registry.get(run_id))
            except UnknownRun:
                pass  # deleted since: nothing more to export
    return sorted(current, key=_export_order)


for _command in (curves_command, bundle_command, import_command, tensorboard_command, mlflow_command):
    _command.__doc__ = help_paragraphs(_command.__doc__)
