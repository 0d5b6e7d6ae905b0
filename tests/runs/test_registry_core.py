"""The registry's API on a real SQLite file: enqueue, look up, claim, status, results, delete."""

from __future__ import annotations

import math
import re
import secrets
import sqlite3
from datetime import datetime, timezone

import pytest

from igx.errors import IgxError, UnknownRun
from igx.runs import registry as registry_module
from igx.runs.heartbeats import Beat, Progress
from igx.runs.records import Evaluation, NewRun, WorkerIdentity
from igx.runs.registry import Registry


@pytest.fixture
def registry(tmp_path, monkeypatch):
    monkeypatch.setenv("IGX_HOME", str(tmp_path / "home"))
    monkeypatch.delenv("IGX_DATABASE_URL", raising=False)
    with Registry() as opened:
        yield opened


def new_runs(group="g-a", seeds=range(3), algo="ppo", env="late_explore", frames_total=1000):
    return [NewRun(group, algo, env, seed, frames_total, {"lr": 1e-4, "seed": seed}) for seed in seeds]


def evaluation(frames, mean):
    return Evaluation("ignored", frames, mean, 0.1, 12.0, 0.5, 16)


def table_count(registry, table, run_id):
    path = registry.url.removeprefix("sqlite:///")
    with sqlite3.connect(path) as conn:
        return conn.execute(f"select count(*) from {table} where run_id = ?", (run_id,)).fetchone()[0]


def test_default_location_is_igx_home(registry, tmp_path):
    assert registry.url == f"sqlite:///{tmp_path / 'home' / 'registry.db'}"
    assert (tmp_path / "home" / "registry.db").exists()


def test_add_runs_queues_named_runs_and_is_idempotent(registry):
    first = registry.add_runs(new_runs())
    assert [run.name for run in first] == [f"late_explore__ppo__s{seed}" for seed in range(3)]
    assert all(re.fullmatch(r"[0-9a-f]{8}", run.id) for run in first)
    assert {run.status for run in first} == {"queued"}
    assert first[0].config == {"lr": 1e-4, "seed": 0}
    assert first[0].created_at.tzinfo == timezone.utc
    again = registry.add_runs(new_runs(seeds=range(5)))
    assert [run.id for run in again[:3]] == [run.id for run in first]
    assert len(registry.list_runs(limit=None)) == 5
    assert [event.message for event in registry.events(first[0].id)] == ["created"]


def test_to_json_has_the_stable_keys(registry):
    run = registry.add_runs(new_runs(seeds=[0]))[0]
    as_json = run.to_json()
    assert list(as_json) == [
        "id", "name", "group", "algo", "env", "seed", "status", "frames", "frames_total",
        "last_eval_return", "created_at", "updated_at", "started_at", "finished_at",
        "heartbeat_at", "host", "pid", "attempts",
    ]
    assert as_json["created_at"].endswith("Z")
    assert datetime.fromisoformat(as_json["created_at"]) == run.created_at
    assert as_json["started_at"] is None


def test_prefixes_resolve_and_bad_ones_are_named(registry, monkeypatch):
    planned = iter(["abcd1111", "abcd2222", "ef012345"])
    real_token_hex = secrets.token_hex
    monkeypatch.setattr(secrets, "token_hex", lambda n: next(planned) if n == 4 else real_token_hex(n))
    registry.add_runs(new_runs())
    assert registry.get("abcd1").id == "abcd1111"
    assert registry.get("EF01").id == "ef012345"
    assert registry.resolve_ids(["abcd2", "ef01", "abcd2222"]) == ["abcd2222", "ef012345"]
    with pytest.raises(UnknownRun, match="'abcd' is ambiguous: it matches abcd1111, abcd2222"):
        registry.get("abcd")
    with pytest.raises(UnknownRun, match="'ef0' .*at least 4"):
        registry.get("ef0")
    with pytest.raises(UnknownRun, match="'9999'"):
        registry.get("9999")
    with pytest.raises(UnknownRun, match="'nope!'"):
        registry.resolve_ids(["abcd1", "nope!"])


def test_list_runs_filters_orders_and_limits(registry):
    registry.add_runs(new_runs(group="g-a", algo="ppo"))
    registry.add_runs(new_runs(group="g-b", algo="elf", env="early_explore"))
    newest_first = registry.list_runs(limit=None)
    assert [run.created_at for run in newest_first] == sorted((r.created_at for r in newest_first), reverse=True)
    assert {run.algo for run in newest_first[:3]} == {"elf"}
    assert len(registry.list_runs(limit=2)) == 2
    assert {run.group for run in registry.list_runs(algo="ppo")} == {"g-a"}
    assert {run.algo for run in registry.list_runs(env="early_explore")} == {"elf"}
    assert len(registry.list_runs(group="g-b")) == 3
    assert registry.list_runs(status="finished") == []
    assert len(registry.list_runs(status=["queued", "finished"], limit=4)) == 4
    assert [run.seed for run in registry.group_runs("g-a")] == [0, 1, 2]
    with pytest.raises(IgxError, match="unknown run status 'done'"):
        registry.list_runs(status="done")


def test_claim_takes_one_group_oldest_first(registry):
    older = registry.add_runs(new_runs(group="g-old"))
    registry.add_runs(new_runs(group="g-new"))
    worker = WorkerIdentity.current()
    claimed = registry.claim(worker, limit=5)
    assert [run.id for run in claimed] == [run.id for run in older]
    assert {run.status for run in claimed} == {"running"}
    assert claimed[0].pid == worker.pid and claimed[0].attempts == 1 and claimed[0].heartbeat_at
    only_seed_1 = [r.id for r in registry.group_runs("g-new") if r.seed == 1]
    assert [run.seed for run in registry.claim(worker, run_ids=only_seed_1)] == [1]
    assert [run.seed for run in registry.claim(worker, group="g-new", limit=5)] == [0, 2]
    assert registry.claim(worker) == []


def test_claim_limit_can_depend_on_the_environment(registry):
    from igx.agents.config import default_batch_for_env

    registry.add_runs(new_runs(group="g-doom", seeds=range(3), env="monster_room_1"))
    registry.add_runs(new_runs(group="g-grid", seeds=range(12)))
    worker = WorkerIdentity.current()
    assert len(registry.claim(worker, limit=10, limit_for_env=default_batch_for_env)) == 1  # ViZDoom: one
    assert len(registry.claim(worker, group="g-grid", limit=10, limit_for_env=default_batch_for_env)) == 10
    assert len(registry.claim(worker, group="g-doom", limit=2)) == 2  # an explicit limit is the user's


def resolved_runs(algo, env, seeds, family="minigrid", **overrides):
    from igx.agents.config import resolve

    resolved = resolve(algo, env, family, overrides)
    return [NewRun(resolved.group, algo, env, seed, 1000, {**resolved.config, "seed": seed}) for seed in seeds]


def test_a_claim_with_a_batch_key_fills_up_with_other_maps_of_one_configuration(registry):
    """Runs of one configuration on several Minigrid maps share a batch key: after the oldest
    group's own seeds, the claim takes the next such group's, never another configuration's."""
    from igx.agents.config import batch_key

    late = registry.add_runs(resolved_runs("ppo", "late_explore", range(3)))
    registry.add_runs(resolved_runs("elf", "open", range(2)))
    opened = registry.add_runs(resolved_runs("ppo", "open", range(3)))
    registry.add_runs(resolved_runs("ppo", "open", range(2), lr=5e-4))
    registry.add_runs(resolved_runs("ppo", "example_1", range(2), family="graph"))
    worker = WorkerIdentity.current()
    claimed = registry.claim(worker, limit=5, batch_key=batch_key)
    assert [run.id for run in claimed] == [r.id for r in late] + [r.id for r in opened[:2]]
    assert [(run.env, run.seed) for run in registry.claim(worker, limit=5, batch_key=batch_key)] == [("open", 0), ("open", 1)]  # ELF
    assert [run.id for run in registry.claim(worker, limit=5, batch_key=batch_key)] == [opened[2].id]
    lr = registry.claim(worker, limit=5, batch_key=batch_key)
    assert [run.config["lr"] for run in lr] == [5e-4, 5e-4]
    assert [run.env for run in registry.claim(worker, limit=5, batch_key=batch_key)] == ["example_1"] * 2
    assert registry.claim(worker, limit=5, batch_key=batch_key) == []


def test_a_claim_with_a_batch_key_keeps_a_configuration_without_one_to_its_group(registry):
    """Stored configurations that name no known map (an old or foreign row) have no batch key:
    each group is claimed alone, and the claim does not fail."""
    from igx.agents.config import batch_key

    first = registry.add_runs(new_runs(group="g-x"))
    registry.add_runs(new_runs(group="g-y"))
    worker = WorkerIdentity.current()
    assert [run.id for run in registry.claim(worker, limit=5, batch_key=batch_key)] == [r.id for r in first]
    assert {run.group for run in registry.claim(worker, limit=5, batch_key=batch_key)} == {"g-y"}


def test_heartbeat_only_touches_held_runs_and_reports_stops(registry):
    run_a, run_b = registry.add_runs(new_runs(seeds=[0, 1]))
    me = WorkerIdentity.current()
    claims = {run.id: run.claim_token for run in registry.claim(me, limit=2)}
    assert registry.heartbeat({run_a.id: "a stale claim"}, {run_a.id: Progress(500, 1.0)}) == Beat(set(), {run_a.id})
    assert registry.get(run_a.id).frames == 0
    assert registry.request_stop([run_a.id, run_a.id]) == [run_a.id]
    assert registry.heartbeat(claims, {run_a.id: Progress(500, 1.0)}) == Beat({run_a.id}, set())
    assert registry.get(run_a.id).frames == 500
    interrupted = registry.set_status(run_a.id, "interrupted", message="stop requested by user")
    assert interrupted.finished_at is not None and not interrupted.stop_requested
    assert registry.request_stop([run_a.id]) == []  # not running any more


def test_status_changes_and_requeue(registry):
    run_a, run_b, run_c = registry.add_runs(new_runs())
    me = WorkerIdentity.current()
    registry.claim(me, limit=3)
    finished = registry.set_status(run_a.id, "finished")
    assert finished.status == "finished" and finished.finished_at >= finished.started_at
    failed = registry.set_status(run_b.id, "failed", error="ValueError: boom")
    assert failed.error == "ValueError: boom"
    requeued = registry.requeue([run_a.id, run_b.id, run_c.id])  # finished and alive stay
    assert [run.id for run in requeued] == [run_b.id]
    assert requeued[0].status == "queued" and requeued[0].error is None and requeued[0].pid is None
    assert [(e.status, e.message) for e in registry.events(run_b.id)][-2:] == [
        ("failed", "ValueError: boom"),
        ("queued", "resume (was failed)"),
    ]
    assert registry.claim(me)[0].attempts == 2
    with pytest.raises(IgxError, match="unknown run status"):
        registry.set_status(run_a.id, "paused")
    with pytest.raises(UnknownRun):
        registry.set_status("00000000", "failed")


def test_progress_checkpoint_and_log_path(registry):
    run = registry.add_runs(new_runs(seeds=[0]))[0]
    registry.update_progress(run.id, frames=4096, last_eval_return=0.25)
    registry.record_checkpoint(run.id, path="/ckpt/last.pt", sha256="ab" * 32, frames=4096)
    registry.set_log_path(run.id, "/logs/run.log")
    stored = registry.get(run.id)
    assert (stored.frames, stored.last_eval_return) == (4096, 0.25)
    assert (stored.checkpoint, stored.checkpoint_sha256, stored.checkpoint_frames) == ("/ckpt/last.pt", "ab" * 32, 4096)
    assert stored.log_path == "/logs/run.log"
    with pytest.raises(UnknownRun):
        registry.update_progress("00000000", frames=1)


def test_evaluation_upserts_are_idempotent_and_set_last_return(registry):
    run = registry.add_runs(new_runs(seeds=[0]))[0]
    registry.add_evaluations(run.id, [evaluation(8192, 0.4), evaluation(16384, 0.6)])
    registry.add_evaluations(run.id, [evaluation(8192, 0.5)])  # a replay, out of order
    assert [(e.frames, e.return_mean) for e in registry.evaluations(run.id)] == [(8192, 0.5), (16384, 0.6)]
    assert registry.get(run.id).last_eval_return == 0.6
    assert registry.evaluations(run.id)[0].run_id == run.id
    assert registry.evaluations(run.id)[0].to_json() == {
        "frames": 8192, "return_mean": 0.5, "return_std": 0.1,
        "episode_length_mean": 12.0, "success_rate": 0.5, "episodes": 16,
    }
    other = registry.add_runs(new_runs(seeds=[1]))[0]
    both = registry.evaluations_for([run.id, other.id])
    assert [len(both[run.id]), both[other.id]] == [2, []]


def test_metric_upserts_are_idempotent(registry):
    run = registry.add_runs(new_runs(seeds=[0]))[0]
    rows = [("loss/policy", frames, frames / 10) for frames in range(0, 1000, 100)]
    registry.add_metrics(run.id, rows)
    registry.add_metrics(run.id, rows[5:] + [("loss/policy", 900, -1.0), ("loss/value", 0, math.nan)])
    stored = registry.metrics(run.id)
    assert len(stored) == 11
    assert stored[9] == ("loss/policy", 900, -1.0)
    assert math.isnan(stored[10][2])
    assert [frames for _, frames, _ in registry.metrics(run.id, "loss/policy")] == list(range(0, 1000, 100))
    with pytest.raises(UnknownRun):
        registry.add_metrics("00000000", rows)


def test_delete_cascades(registry):
    run, kept = registry.add_runs(new_runs(seeds=[0, 1]))
    for target in (run, kept):
        registry.add_metrics(target.id, [("loss/policy", 1, 1.0)])
        registry.add_evaluations(target.id, [evaluation(8192, 0.5)])
    registry.delete_runs([run.id, "00000000"])
    with pytest.raises(UnknownRun):
        registry.get(run.id)
    for table in ("status_events", "evaluations", "metrics"):
        assert table_count(registry, table, run.id) == 0
        assert table_count(registry, table, kept.id) == 1
    assert registry.metrics(run.id) == [] and registry.evaluations(run.id) == []


def test_claim_token_changes_per_claim(registry):
    run = registry.add_runs(new_runs(seeds=[0]))[0]
    me = WorkerIdentity.current()
    path = registry.url.removeprefix("sqlite:///")

    def token():
        with sqlite3.connect(path) as conn:
            return conn.execute("select claim_token from runs where id = ?", (run.id,)).fetchone()[0]

    registry.claim(me)
    first = token()
    registry.set_status(run.id, "interrupted")
    registry.requeue([run.id])
    assert token() is None
    registry.claim(me)
    assert token() not in (None, first)


def test_heartbeat_constants():
    assert (registry_module.HEARTBEAT_SECONDS, registry_module.LOST_AFTER_SECONDS) == (10, 60)
