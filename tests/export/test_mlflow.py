"""`igx export mlflow`: a real MLflow tracking store (the default SQLite one under IGX_HOME), read
back with MlflowClient; exporting again updates the same MLflow runs and never logs a point twice."""

from __future__ import annotations

import json
import math
import sys

from clitools import igx
from export.runs_data import add_group, require, write_points

EVALUATION_TAGS = {"eval/return_mean": "return_mean", "eval/success_rate": "success_rate",
                   "eval/episode_length_mean": "episode_length_mean"}


def mlflow_runs(client):
    experiment = client.get_experiment_by_name("igx")
    return {run.data.tags["igx.id"]: run for run in client.search_runs([experiment.experiment_id])}


def assert_history(client, mlflow_id: str, registry, run_id: str) -> None:
    expected = {tag: [(p.frames, getattr(p, name)) for p in registry.evaluations(run_id)] for tag, name in EVALUATION_TAGS.items()}
    for key, frames, value in registry.metrics(run_id):
        expected.setdefault(key, []).append((frames, value))
    for tag, points in expected.items():
        history = sorted((m.step, m.value) for m in client.get_metric_history(mlflow_id, tag))
        assert [step for step, _ in history] == [frames for frames, _ in points], tag  # each step once
        assert all((math.isnan(a) and math.isnan(b)) or a == b for (_, a), (_, b) in zip(history, points)), tag


def test_export_reads_back_with_mlflow_client_and_again_updates_in_place(homes):
    require("mlflow", "mlflow")
    from mlflow.tracking import MlflowClient

    registry = homes.use("home")
    live = add_group(registry, env="example_1", algo="ppo", seeds=[0], points=3, status="running")[0]
    done = add_group(registry, env="late_explore", algo="bc", seeds=[1], points=4, status="failed")[0]
    first = igx("export", "mlflow")
    assert first.exit_code == 0, first.output
    client = MlflowClient(tracking_uri=f"sqlite:///{homes.path('home') / 'mlflow' / 'mlflow.db'}")
    found = mlflow_runs(client)
    assert sorted(found) == sorted([live, done])
    for run_id, mlflow_run in found.items():
        run = registry.get(run_id)
        assert mlflow_run.data.params == {key: value if isinstance(value, str) else json.dumps(value)
                                          for key, value in run.config.items()}
        assert {key: mlflow_run.data.tags[key] for key in ("igx.group", "igx.algo", "igx.env", "igx.seed", "igx.status")} \
            == {"igx.group": run.group, "igx.algo": run.algo, "igx.env": run.env, "igx.seed": str(run.seed),
                "igx.status": run.status}
        assert_history(client, mlflow_run.info.run_id, registry, run_id)
    assert found[live].info.status == "RUNNING" and found[done].info.status == "FAILED"

    write_points(registry, live, 0, range(3, 5), 2048)  # it trains on, then finishes
    registry.update_progress(live, frames=4 * 2048)
    registry.set_status(live, "finished")
    again = igx("export", "mlflow")
    assert again.exit_code == 0 and f"{2 * 3 + 2 * 3} new points" in again.stderr, again.output
    updated = mlflow_runs(client)
    assert {run_id: run.info.run_id for run_id, run in updated.items()} == {k: v.info.run_id for k, v in found.items()}
    assert updated[live].info.status == "FINISHED" and updated[live].data.tags["igx.status"] == "finished"
    assert_history(client, updated[live].info.run_id, registry, live)
    assert "0 new points" in igx("export", "mlflow", "--algo", "ppo").stderr
    assert len(client.search_runs([updated[live].info.experiment_id])) == 2


def test_without_mlflow_it_says_what_to_install(homes, monkeypatch):
    add_group(homes.use("home"), env="example_1", algo="ppo", seeds=[0])
    for module in [name for name in sys.modules if name.split(".")[0] == "mlflow"]:
        monkeypatch.delitem(sys.modules, module)
    monkeypatch.setitem(sys.modules, "mlflow", None)  # as if it were not installed
    missing = igx("export", "mlflow")
    assert missing.exit_code == 2 and 'pip install "igx[mlflow]"' in missing.stderr
    assert len(missing.stderr.strip().splitlines()) == 1
    assert not (homes.path("home") / "mlflow").exists()


def test_a_tracking_uri_mlflow_cannot_open_is_one_line_naming_the_valid_stores(homes):
    require("mlflow", "mlflow")
    add_group(homes.use("home"), env="example_1", algo="ppo", seeds=[0])
    refused = igx("export", "mlflow", "--tracking-uri", "bogus://x")
    assert refused.exit_code == 2, refused.output
    assert "--tracking-uri bogus://x: MLflow cannot open it" in refused.stderr
    assert "valid stores: sqlite:///PATH" in refused.stderr and "Traceback" not in refused.output
    assert len(refused.stderr.strip().splitlines()) == 1


def test_igx_tags_and_notes_travel_to_mlflow_and_follow_changes(homes):
    """`igx tag` keys arrive as `igx.tag.<key>` (a removed one goes), notes as the run's description."""
    require("mlflow", "mlflow")
    from mlflow.tracking import MlflowClient

    registry = homes.use("home")
    run_id = add_group(registry, env="example_1", algo="ppo", seeds=[0], points=2, status="finished")[0]
    assert igx("tag", run_id, "baseline=yes", "lr=low").exit_code == 0
    assert igx("note", run_id, "first try").exit_code == 0
    assert igx("export", "mlflow").exit_code == 0
    client = MlflowClient(tracking_uri=f"sqlite:///{homes.path('home') / 'mlflow' / 'mlflow.db'}")
    tags = mlflow_runs(client)[run_id].data.tags
    assert tags["igx.tag.baseline"] == "yes" and tags["igx.tag.lr"] == "low"
    assert tags["mlflow.note.content"].endswith(": first try")

    assert igx("tag", run_id, "--remove", "baseline").exit_code == 0
    assert igx("tag", run_id, "lr=high").exit_code == 0
    again = igx("export", "mlflow")
    assert again.exit_code == 0, again.output
    tags = mlflow_runs(client)[run_id].data.tags
    assert "igx.tag.baseline" not in tags and tags["igx.tag.lr"] == "high"
    assert len(mlflow_runs(client)) == 1
