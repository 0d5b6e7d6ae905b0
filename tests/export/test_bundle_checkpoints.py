"""`igx export bundle --checkpoints`: a run's recorded checkpoint travels with it, lands where
`igx resume` looks, and a run that was running arrives `interrupted`, resumable from it."""

from __future__ import annotations

import hashlib

from clitools import igx, igx_json
from export.runs_data import add_group, table_sizes
from igx.runs.registry import Registry

SMALL = ("--eval-every", "320", "--set", "eval_episodes=8", "--set", "num_envs=2", "--set", "steps_per_env=32",
         "--set", "minibatch_size=64")  # 64 frames an update: a checkpoint at update 10 = 640 frames


def record_checkpoint(registry, run_id: str, folder, frames: int, payload: bytes):
    """A checkpoint file (with its sha256 beside it, as a worker writes it) recorded for the run."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"checkpoint-{frames:012d}-a000001.pt"
    digest = hashlib.sha256(payload).hexdigest()
    path.write_bytes(payload)
    path.with_name(path.name + ".sha256").write_text(digest)
    registry.record_checkpoint(run_id, path=str(path), sha256=digest, frames=frames)
    return path, digest


def test_checkpoints_travel_and_a_running_run_arrives_interrupted(homes, tmp_path):
    source = homes.use("source")
    live, done, gone = add_group(source, env="example_1", algo="ppo", seeds=[0, 1, 2], status="running")
    source.set_status(done, "finished")
    _, live_digest = record_checkpoint(source, live, homes.path("source") / "runs" / live, 4096, b"live state")
    record_checkpoint(source, done, homes.path("source") / "runs" / done, 6144, b"final state")
    record_checkpoint(source, gone, homes.path("source") / "runs" / gone, 2048, b"lost state")[0].unlink()
    bundle = tmp_path / "with-checkpoints.zip"
    exported = igx("export", "bundle", str(bundle), "--checkpoints")
    assert exported.exit_code == 0 and "2 checkpoints" in exported.stderr, exported.output
    assert f"checkpoint not carried: {gone}" in exported.stderr

    target = homes.use("target")
    imported = igx_json("import", str(bundle), "--json")
    assert sorted(imported["created"]) == sorted([live, done, gone]) and len(imported["checkpoints"]) == 2
    assert target.get(gone).status == "lost" and target.get(gone).checkpoint is None
    run = target.get(live)
    assert run.status == "interrupted" and run.claim_token is None and run.checkpoint_frames == 4096
    placed = homes.path("target") / "runs" / live / "checkpoint-000000004096-a000001.pt"
    assert run.checkpoint == str(placed) and run.checkpoint_sha256 == live_digest
    assert placed.read_bytes() == b"live state" and placed.with_name(placed.name + ".sha256").read_text() == live_digest
    assert "its checkpoint came along" in target.events(live)[-1].message
    assert target.get(done).status == "finished" and target.get(done).checkpoint.startswith(str(homes.path("target")))
    assert igx_json("import", str(bundle), "--json")["unchanged"] == sorted([live, done, gone])


def test_a_refused_import_removes_the_checkpoints_it_placed(homes, tmp_path):
    source = homes.use("source")
    first, second = add_group(source, env="example_1", algo="ppo", seeds=[0, 1])
    for run_id in (first, second):
        record_checkpoint(source, run_id, homes.path("source") / "runs" / run_id, 6144, run_id.encode())
    bundle = tmp_path / "b.zip"
    assert igx("export", "bundle", str(bundle), "--checkpoints").exit_code == 0

    target = homes.use("target")
    taken = homes.path("target") / "runs" / second / "checkpoint-000000006144-a000001.pt"
    taken.parent.mkdir(parents=True)
    taken.write_bytes(b"another run's file")  # not the checkpoint the bundle carries
    refused = igx("import", str(bundle))
    assert refused.exit_code == 2 and f"already holds another checkpoint of run {second}" in refused.stderr
    assert not (homes.path("target") / "runs" / first).exists()  # placed, then removed again
    assert taken.read_bytes() == b"another run's file" and table_sizes(target)["runs"] == 0


def test_a_run_resumes_in_the_registry_it_was_imported_into(homes, tmp_path):
    """Real training: a run that crashed after its checkpoint at 640 frames is carried to
    another registry and resumed there; it finishes from that checkpoint, exactly."""
    homes.use("source")
    assert igx("run", "--algo", "ppo", "--env", "example_1", "--frames", "768", *SMALL).exit_code == 0
    source = Registry()
    run = source.list_runs()[0]
    folder = homes.path("source") / "runs" / run.id
    at_640 = folder / "checkpoint-000000000640-a000001.pt"
    source.record_checkpoint(run.id, path=str(at_640), sha256=at_640.with_name(at_640.name + ".sha256").read_text(),
                             frames=640)
    source.update_progress(run.id, frames=640)
    source.set_status(run.id, "running", message="the worker died after its checkpoint at 640 frames")
    assert igx("export", "bundle", str(tmp_path / "crashed.zip"), "--checkpoints").exit_code == 0
    homes.use("target")
    assert igx("import", str(tmp_path / "crashed.zip")).exit_code == 0
    target = Registry()
    assert target.get(run.id).status == "interrupted"
    assert igx("resume", run.id).exit_code == 0
    resumed = target.get(run.id)
    assert resumed.status == "finished" and resumed.frames == 768
    assert target.evaluations(run.id) == source.evaluations(run.id)  # exact: the same points again
    log = (homes.path("target") / "runs" / run.id / "log.txt").read_text()
    assert "update 11 frames 704/768" in log and "update 10 frames" not in log  # from the checkpoint, not from 0
