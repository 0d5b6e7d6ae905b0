"""`igx run/resume --executor ray` on a real local Ray cluster, the registry on real PostgreSQL.

One sweep trained through Ray without interruption is the twin the other tests compare with: a
run whose Ray worker is SIGKILLed, and a sweep whose driver gets Ctrl-C, must end with the same
evaluation rows and the same final weights once resumed (through Ray, or by local workers).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from clitools import igx, igx_json
from exact_resume import assert_same_weights, final_weights, wait_for
from igx.runs.liveness import current_host
from igx.runs.registry import Registry

pytestmark = pytest.mark.timeout(300)

# 20 updates of 8 envs x 128 steps: a checkpoint at update 10, so a kill after it has 10 updates of
# room before the end, and one at 20; evaluations at frame 0 and every 2 updates.
FRAMES = 20480
SWEEP = ["--algo", "ppo", "--env", "example_1", "--frames", str(FRAMES), "--eval-every", "2048",
         "--set", "eval_episodes=32", "--set", "num_envs=8",
         "--batch-seeds", "1"]  # a Ray task a run: these tests are about tasks, not batching
EVAL_FRAMES = list(range(0, FRAMES + 1, 2048))
FIRST_CHECKPOINT = 10240
SEEDS = 3  # on 2 Ray CPUs: two tasks run, one waits


@dataclass
class Twin:
    """What an uninterrupted sweep ended with, seed by seed."""

    database_url: str
    storage: Path
    runs: list[dict]  # `igx show --json` of each run

    def evaluations(self, seed: int) -> list[dict]:
        return next(run["evaluations"] for run in self.runs if run["seed"] == seed)

    def weights(self, seed: int) -> dict:
        run_id = next(run["id"] for run in self.runs if run["seed"] == seed)
        return final_weights(self.storage / run_id)


def start_cli(*args: str, **env: str) -> subprocess.Popen:
    """`igx ARGS` as a separate driver process (its own Ray connection, signals of its own)."""
    environment = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    environment.pop("RAY_ADDRESS", None)
    environment.update(env)
    return subprocess.Popen([sys.executable, "-m", "igx", *args], env=environment, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)


@pytest.fixture
def drivers():
    """`start_cli`, with whatever is still running killed when the test ends (a failed test)."""
    started: list[subprocess.Popen] = []
    yield lambda *args, **env: started.append(start_cli(*args, **env)) or started[-1]
    for cli in started:
        if cli.poll() is None:
            cli.kill()
            cli.communicate()


def finish(cli: subprocess.Popen, timeout: float = 240) -> tuple[int, str]:
    _, err = cli.communicate(timeout=timeout)
    return cli.returncode, err


def runs_by_seed(url: str) -> dict:
    with Registry(url) as registry:
        return {run.seed: run for run in registry.list_runs(limit=None)}


def assert_same_as_twin(twin: Twin, run_id: str, storage: Path) -> None:
    shown = igx_json("show", run_id, "--json")
    assert shown["status"] == "finished"
    assert shown["evaluations"] == twin.evaluations(shown["seed"])
    assert_same_weights(final_weights(storage / run_id), twin.weights(shown["seed"]))


@pytest.fixture(scope="module")
def twin(ray_cluster, postgres_server, tmp_path_factory) -> Twin:
    """Three seeds trained through Ray (on this process's own Ray connection) into PostgreSQL."""
    folder = tmp_path_factory.mktemp("ray-sweep")
    storage, url = folder / "storage", postgres_server.new_database()
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("IGX_HOME", str(folder / "home"))
        patch.setenv("IGX_DATABASE_URL", url)
        patch.delenv("IGX_STORAGE", raising=False)
        result = igx("run", *SWEEP, "--seeds", str(SEEDS), "--executor", "ray", "--storage", str(storage))
        assert result.exit_code == 0, result.output
        shown = [igx_json("show", run["id"], "--json") for run in igx_json("ls", "--json")]
    return Twin(database_url=url, storage=storage, runs=shown)


def test_a_sweep_through_ray_into_postgresql_finishes_with_complete_evaluations(twin):
    assert sorted(run["seed"] for run in twin.runs) == list(range(SEEDS))
    for run in twin.runs:
        assert run["status"] == "finished" and run["frames"] == FRAMES and run["attempts"] == 1
        assert [e["frames"] for e in run["evaluations"]] == EVAL_FRAMES
        assert all(e["episodes"] == 32 for e in run["evaluations"])
        assert Path(run["checkpoint"]).parent == twin.storage / run["id"]
        assert Path(run["log_path"]).is_file() and run["host"] == current_host()
    assert len({run["pid"] for run in twin.runs}) >= 2  # Ray's workers trained them side by side


def test_rerunning_the_sweep_is_idempotent_and_any_machine_reads_it(twin, cluster_home, monkeypatch):
    monkeypatch.setenv("IGX_DATABASE_URL", twin.database_url)
    again = igx("run", *SWEEP, "--seeds", str(SEEDS), "--executor", "ray", "--storage", str(twin.storage))
    assert again.exit_code == 0, again.output
    assert again.output.count("already finished: skipped") == SEEDS
    another_machine = cluster_home / "elsewhere"
    monkeypatch.setenv("IGX_HOME", str(another_machine))
    listed = igx_json("ls", "--json")
    assert {r["id"]: r["updated_at"] for r in listed} == {r["id"]: r["updated_at"] for r in twin.runs}
    assert not another_machine.exists()  # reading a server registry needs no data directory


@pytest.mark.slow  # the default suite keeps a full sweep through Ray into PostgreSQL
def test_a_killed_ray_worker_leaves_its_run_lost_and_resume_is_exact(twin, ray_cluster, cluster_home, drivers):
    url, storage = os.environ["IGX_DATABASE_URL"], cluster_home / "storage"
    driver = drivers("run", *SWEEP, "--executor", "ray", "--ray-address", ray_cluster, "--storage", str(storage))
    with Registry(url) as registry:
        def checkpointed_midway():
            runs = registry.list_runs(limit=None)
            ready = runs and runs[0].status == "running" and (runs[0].checkpoint_frames or 0) >= FIRST_CHECKPOINT
            return ready and runs[0]

        run = wait_for(checkpointed_midway, timeout=120, period=0.02)
        assert run.host == current_host()
        os.kill(run.pid, signal.SIGKILL)  # the Ray worker process, not the driver
        code, err = finish(driver)
        assert code == 1, err
        assert "Ray task died" in err and "igx resume" in err
        lost = registry.get(run.id)
        assert lost.status == "lost", f"the run was {lost.status}: the kill came too late to prove anything"
        assert lost.frames < FRAMES and registry.events(run.id)[-1].message.startswith("Ray task died")
    resumed = drivers("resume", run.id, "--executor", "ray", "--storage", str(storage), RAY_ADDRESS=ray_cluster)
    code, err = finish(resumed)
    assert code == 0, err
    assert "was lost: resuming from its last checkpoint" in err
    assert_same_as_twin(twin, run.id, storage)
    assert igx_json("show", run.id, "--json")["attempts"] == 2


@pytest.mark.slow  # the default suite keeps a full sweep through Ray into PostgreSQL
def test_ctrl_c_on_the_driver_checkpoints_and_stops_the_cluster_runs(twin, ray_cluster, cluster_home, drivers):
    url, storage = os.environ["IGX_DATABASE_URL"], cluster_home / "storage"
    sweep = ["run", *SWEEP, "--seeds", str(SEEDS), "--storage", str(storage)]
    driver = drivers(*sweep, "--executor", "ray", "--ray-address", ray_cluster)

    with Registry(url) as registry:
        def two_training():
            runs = registry.list_runs(limit=None)
            return len([r for r in runs if r.status == "running" and r.frames > 0]) == 2

        wait_for(two_training, timeout=120, period=0.05)
    driver.send_signal(signal.SIGINT)  # the driver only: it must stop the cluster's workers
    code, err = finish(driver)
    assert code == 130, err
    runs = runs_by_seed(url)
    trained = [r for r in runs.values() if r.frames > 0]
    assert len(trained) == 2 and all(r.status == "interrupted" for r in trained)
    for run in trained:
        assert run.checkpoint_frames == run.frames < FRAMES and f"{run.frames:012d}" in run.checkpoint
    # the third, whose task was still pending, never started: queued, or interrupted by the
    # command's end (igx run marks the runs it never started so that `igx resume` finds them)
    [pending] = [r for r in runs.values() if r.frames == 0]
    assert pending.checkpoint is None and pending.attempts == 0 and pending.status in ("queued", "interrupted")
    again = igx(*sweep, "--executor", "local", "--jobs", "2")  # resumed by local workers
    assert again.exit_code == 0, again.output
    assert again.output.count("was interrupted: resuming from its last checkpoint") == len(trained)
    for run in runs.values():
        assert_same_as_twin(twin, run.id, storage)


def test_storage_a_node_cannot_see_is_refused_before_training(ray_cluster, cluster_home):
    """The driver gets a private tmpfs over the storage path (its own mount namespace), so the
    Ray node, outside it, cannot see what the driver writes there."""
    storage = cluster_home / "storage"
    storage.mkdir()
    private = f'mount -t tmpfs igx-private "{storage}" && exec "$@"'
    as_root = [] if os.geteuid() == 0 else ["--map-root-user"]  # a user namespace may mount too
    command = ["unshare", "--mount", "--propagation", "private", *as_root, "sh", "-c", private, "sh",
               sys.executable, "-m", "igx", "run", *SWEEP, "--executor", "ray",
               "--ray-address", ray_cluster, "--storage", str(storage)]
    environment = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    done = subprocess.run(command, env=environment, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert f"storage {storage} is not shared with Ray node" in done.stderr and "cannot read" in done.stderr
    never_trained = list(runs_by_seed(os.environ["IGX_DATABASE_URL"]).values())
    assert [(run.frames, run.checkpoint, run.attempts) for run in never_trained] == [(0, None, 0)]
