"""`igx logs ID [-f]`: the run's log holds one progress line per update (frames/total, frames/s, the
update's losses, last evaluation) beside its evaluations; -f follows it until the run ends; a
worker whose claim is gone writes no progress line (the fence the registry writes follow)."""

import logging
import os
import re
import subprocess
import sys

import pytest

from clitools import igx, igx_json
from exact_resume import enqueue, start_worker
from igx.agents.loop import UpdateProgress
from igx.runs.claims import ClaimedRegistry
from igx.runs.records import ClaimLost, WorkerIdentity
from igx.runs.sink import FLUSH_SECONDS_ENV, RegistrySink

UPDATE_LINE = re.compile(r"INFO update (\d+) frames (\d+)/8192 \(\d+\.\d%\) (\d+) frames/s (.*) last eval (\S+)")


def test_logs_shows_a_line_per_update_with_its_losses_and_the_evaluations(igx_home):
    made = igx("run", "--algo", "ppo", "--env", "example_1", "--frames", "8192", "--eval-every", "4096",
               "--eval-episodes", "8")
    assert made.exit_code == 0, made.output
    (run,) = igx_json("ls", "--json")
    result = igx("logs", run["id"][:6])
    assert result.exit_code == 0, result.output
    updates = [UPDATE_LINE.search(line) for line in result.stdout.splitlines() if " update " in line]
    assert [(int(m[1]), int(m[2])) for m in updates] == [(1, 2048), (2, 4096), (3, 6144), (4, 8192)]
    assert all(int(m[3]) > 0 for m in updates)
    losses = dict(pair.split("=") for pair in updates[0][4].split())
    assert sorted(losses) == ["loss/entropy_bonus", "loss/ppo_clip", "loss/value_clipped"]
    recorded = igx_json("show", run["id"], "--metric", "loss/ppo_clip", "--json")["points"]
    assert [float(m[4].split("loss/ppo_clip=")[1].split()[0]) for m in updates] == pytest.approx(
        [value for _, value in recorded], rel=1e-3)  # the update's own values, as the registry has them
    evaluations = igx_json("show", run["id"], "--json")["evaluations"]
    assert updates[0][5] == f"{evaluations[0]['return_mean']:.4f}" and updates[2][5].startswith(
        f"{evaluations[1]['return_mean']:.4f}")  # the last evaluation before each update
    assert result.stdout.count(" eval frames=") == 3 and "finished at 8192 frames" in result.stdout


def test_unknown_ids_and_runs_without_a_log(igx_home):
    unknown = igx("logs", "zzzzzz")
    errors = [line for line in unknown.stderr.splitlines() if line.startswith("error: ")]
    assert unknown.exit_code == 2 and len(errors) == 1 and "zzzzzz" in errors[0], unknown.output
    registry, run_id = enqueue(igx_home, "ppo", "example_1", "graph", 0, {"frames": 2048})
    registry.close()
    queued = igx("logs", run_id)
    assert queued.exit_code == 0 and "has no log yet" in queued.stderr and queued.stdout == "", queued.output


def test_follow_prints_the_log_as_it_grows_and_exits_0_when_the_run_ends(igx_home, tmp_path):
    registry, run_id = enqueue(igx_home, "ppo", "example_1", "graph", 0,
                               {"frames": 16384, "eval_every": 8192, "eval_episodes": 8})
    env = dict(os.environ, IGX_HOME=str(igx_home), PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    follower = subprocess.Popen([sys.executable, "-m", "igx", "logs", "-f", run_id], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    worker = start_worker(igx_home, run_id)  # started after the follower: it begins on a queued run
    try:
        out, err = follower.communicate(timeout=300)
    finally:
        for process in (worker, follower):
            if process.poll() is None:
                process.kill()
    assert worker.wait(timeout=60) == 0
    assert follower.returncode == 0, err
    run = registry.get(run_id)
    assert run.status == "finished"
    with open(run.log_path) as handle:
        assert out == handle.read()  # every line, once, in order
    assert out.count(" update ") == 8 and "finished at 16384 frames" in out
    registry.close()


def test_a_worker_whose_claim_is_gone_logs_no_progress_line(igx_home, tmp_path, monkeypatch):
    monkeypatch.setenv(FLUSH_SECONDS_ENV, "3600")  # the sink writes when told to flush, not on its own
    registry, run_id = enqueue(igx_home, "ppo", "example_1", "graph", 0, {"frames": 8192})
    (claimed,) = registry.claim(WorkerIdentity.current(), run_ids=[run_id])
    log_file = tmp_path / "log.txt"
    log = logging.getLogger(f"igx.test.{run_id}")
    handler = logging.FileHandler(log_file)
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    try:
        sink = RegistrySink(ClaimedRegistry(registry, [claimed]), run_id, log)
        update = UpdateProgress(updates=1, frames=2048, frames_total=8192, frames_per_second=1000.0,
                                losses={"loss/ppo_clip": 0.5})
        sink.progress(update)
        assert log_file.read_text() == ""  # not before its metric rows are recorded
        sink.metrics(2048, {"loss/ppo_clip": 0.5})
        sink.flush()
        assert log_file.read_text().splitlines() == [update.line("-")]
        registry.set_status(run_id, "interrupted")  # another command takes the run over
        registry.requeue([run_id])
        sink.progress(UpdateProgress(2, 4096, 8192, 1000.0, {"loss/ppo_clip": 0.25}))
        sink.metrics(4096, {"loss/ppo_clip": 0.25})
        with pytest.raises(ClaimLost):
            sink.flush()
        assert log_file.read_text().splitlines() == [update.line("-")]  # nothing more
    finally:
        log.removeHandler(handler)
        handler.close()
        registry.close()
