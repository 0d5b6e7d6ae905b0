"""`igx export mlflow`: each igx run as an MLflow run, in any MLflow tracking store.

The MLflow run is found again by its `igx.id` tag, so exporting again updates it: its status and
tags are refreshed and only points beyond those already logged are added. What was logged is
recorded in the run's `igx.exported` tag (per metric key, the last frames), updated in the same
`log_batch` call as the points it covers, so a point is never logged twice.

Params are the resolved configuration (seed included), metrics the evaluation curve
(`eval/return_mean`, `eval/success_rate`, `eval/episode_length_mean`) and every training metric
with step = frames, tags `igx.id`, `igx.group`, `igx.algo`, `igx.env`, `igx.seed`, `igx.status`.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

from igx.errors import ConfigError
from igx.export.series import series_of

INSTALL_HINT = 'pip install "igx[mlflow]"'
ID_TAG, EXPORTED_TAG = "igx.id", "igx.exported"
# MLflow's log_batch takes at most 1,000 entities a call, 100 of them params or tags
METRICS_PER_BATCH, PARAMS_PER_BATCH = 900, 100
MLFLOW_STATUS = {"queued": "SCHEDULED", "running": "RUNNING", "stalled": "RUNNING", "finished": "FINISHED",
                 "failed": "FAILED", "interrupted": "KILLED", "lost": "KILLED"}
ENDED = ("FINISHED", "FAILED", "KILLED")


def require_mlflow(tracking_uri: str) -> None:
    try:
        import mlflow.tracking  # noqa: F401
    except ImportError:
        raise ConfigError(f"exporting to MLflow needs the mlflow-skinny package: {INSTALL_HINT}") from None
    if tracking_uri.startswith("sqlite:"):
        try:
            import alembic  # noqa: F401  MLflow's database stores create their tables with it
        except ImportError:
            raise ConfigError(f"an MLflow sqlite store needs alembic: {INSTALL_HINT}") from None


def default_tracking_uri(folder: Path) -> str:
    """The local store igx uses when no tracking URI is given: a SQLite file in `folder`."""
    return f"sqlite:///{folder / 'mlflow.db'}"


def open_client(tracking_uri: str):
    for name in ("mlflow", "alembic"):  # their table creation logs at INFO on stderr
        logging.getLogger(name).setLevel(logging.WARNING)
    from mlflow.tracking import MlflowClient

    return MlflowClient(tracking_uri=tracking_uri)


STORE_FORMS = "sqlite:///PATH (the default), file:PATH, postgresql://..., mysql://..., http(s)://HOST of an MLflow server"


def open_store(tracking_uri: str, experiment: str, artifact_location: str | None = None):
    """(client, experiment id) of `tracking_uri`; a URI MLflow cannot open is a ConfigError naming
    it and the forms it takes (MLflow reports it only when the store is first used)."""
    from mlflow.exceptions import MlflowException

    try:
        client = open_client(tracking_uri)
        return client, experiment_id(client, experiment, artifact_location)
    except MlflowException as exc:
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ConfigError(f"--tracking-uri {tracking_uri}: MLflow cannot open it ({reason}); "
                          f"valid stores: {STORE_FORMS}") from None


def experiment_id(client, name: str, artifact_location: str | None = None) -> str:
    found = client.get_experiment_by_name(name)
    if found is not None:
        return found.experiment_id
    return client.create_experiment(name, artifact_location=artifact_location)


def runs_by_igx_id(client, experiment: str) -> dict[str, object]:
    """The experiment's MLflow runs that carry an `igx.id` tag, by that id."""
    found: dict[str, object] = {}
    token = None
    while True:
        page = client.search_runs([experiment], max_results=1000, page_token=token)
        for mlflow_run in page:
            igx_id = mlflow_run.data.tags.get(ID_TAG)
            if igx_id is not None:
                found.setdefault(igx_id, mlflow_run)
        token = page.token
        if not token:
            return found


def export_run(client, experiment: str, registry, run, evaluations, existing) -> int:
    """Create or update the MLflow run of `run` (`existing`: its MLflow run, or None); returns
    the points logged."""
    from mlflow.entities import Metric, Param, RunTag

    if existing is None:
        existing = client.create_run(experiment, start_time=_ms(run.created_at), tags=_tags(registry, run),
                                     run_name=run.name)
    mlflow_id = existing.info.run_id
    # params cannot change once logged: log those missing (all of them, unless an export was cut short)
    params = [Param(key, _text(value)) for key, value in sorted(run.config.items()) if key not in existing.data.params]
    for start in range(0, len(params), PARAMS_PER_BATCH):
        client.log_batch(mlflow_id, params=params[start:start + PARAMS_PER_BATCH])
    logged = {key: int(frames) for key, frames in json.loads(existing.data.tags.get(EXPORTED_TAG, "{}")).items()}
    now = int(time.time() * 1000)
    fresh = [(tag, frames, value) for tag, points in sorted(series_of(registry, run, evaluations).items())
             for frames, value in points if frames > logged.get(tag, -1)]
    tags = _tags(registry, run)
    if not fresh and not _changed(existing, run, tags):
        return 0
    for start in range(0, len(fresh), METRICS_PER_BATCH):
        batch = fresh[start:start + METRICS_PER_BATCH]
        for tag, frames, _ in batch:  # sorted by tag, then frames: the last one per tag is the highest
            logged[tag] = frames
        client.log_batch(mlflow_id, metrics=[Metric(tag, value, now, frames) for tag, frames, value in batch],
                         tags=[RunTag(EXPORTED_TAG, json.dumps(logged, sort_keys=True))])
    client.log_batch(mlflow_id, tags=[RunTag(key, value) for key, value in tags.items()])
    for key in existing.data.tags:  # a tag removed in igx goes from MLflow too
        if key.startswith(USER_TAG_PREFIX) and key not in tags:
            client.delete_tag(mlflow_id, key)
    _set_status(client, mlflow_id, run)
    return len(fresh)


def _changed(existing, run, tags: dict[str, str]) -> bool:
    """Whether the MLflow run's tags or status no longer say what the igx run is."""
    logged = existing.data.tags
    stale = any(logged.get(key) != value for key, value in tags.items())
    stale = stale or any(key.startswith(USER_TAG_PREFIX) and key not in tags for key in logged)
    return stale or existing.info.status != MLFLOW_STATUS.get(run.status, "RUNNING")


def _set_status(client, mlflow_id: str, run) -> None:
    status = MLFLOW_STATUS.get(run.status, "RUNNING")
    if status in ENDED:
        end = _ms(run.finished_at or run.updated_at)
        client.set_terminated(mlflow_id, status=status, end_time=end)
    else:
        client.update_run(mlflow_id, status=status)


# `igx tag` keys become `igx.tag.<key>`; `igx note` texts become the run's MLflow description
USER_TAG_PREFIX = "igx.tag."
NOTE_TAG = "mlflow.note.content"


def _tags(registry, run) -> dict[str, str]:
    tags = {ID_TAG: run.id, "igx.group": run.group, "igx.algo": run.algo, "igx.env": run.env,
            "igx.seed": str(run.seed), "igx.status": run.status}
    tags.update({USER_TAG_PREFIX + key: value for key, value in registry.tags_for([run.id]).get(run.id, {}).items()})
    notes = registry.notes_for([run.id]).get(run.id, [])
    if notes:
        tags[NOTE_TAG] = "\n\n".join(f"{note.to_json()['at']}: {note.text}" for note in notes)
    return tags


def _text(value) -> str:
    return value if isinstance(value, str) else json.dumps(value, sort_keys=True)


def _ms(moment) -> int:
    return int(moment.timestamp() * 1000)
