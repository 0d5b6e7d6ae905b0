"""Support for the exact-resume tests: uninterrupted twins, killed workers, comparisons."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from datetime import datetime, timedelta, timezone
from pathlib import Path

import torch

from igx.agents.config import resolve
from igx.runs.checkpoints import checkpoints_in
from igx.runs.records import NewRun
from igx.runs.registry import Registry


def enqueue(home: Path, algo: str, env: str, family: str, seed: int, overrides: dict) -> tuple[Registry, str]:
    os.environ["IGX_HOME"] = str(home)
    home.mkdir(parents=True, exist_ok=True)
    resolved = resolve(algo, env, family, overrides)
    registry = Registry(f"sqlite:///{home / 'registry.db'}")
    run = registry.add_runs([NewRun(group=resolved.group, algo=algo, env=env, seed=seed,
                                    frames_total=int(resolved.config["frames"]),
                                    config={**resolved.config, "seed": seed})])[0]
    return registry, run.id


def start_worker(home: Path, run_id: str) -> subprocess.Popen:
    env = dict(os.environ, IGX_HOME=str(home), IGX_DATABASE_URL=f"sqlite:///{home / 'registry.db'}",
               OMP_NUM_THREADS="1")
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    return subprocess.Popen([sys.executable, "-m", "igx.runs.worker", "--ids", run_id],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def train_uninterrupted(home: Path, run_id: str) -> None:
    worker = start_worker(home, run_id)
    _, err = worker.communicate(timeout=600)
    assert worker.returncode == 0, err.decode()


def kill_at(worker: subprocess.Popen, delay: float) -> bool:
    """SIGKILL after `delay` seconds; False if it had already finished."""
    try:
        worker.wait(timeout=delay)
        return False
    except subprocess.TimeoutExpired:
        worker.kill()
        worker.wait()
        return True


def kill_after_evaluations(worker: subprocess.Popen, registry: Registry, run_id: str, count: int,
                           extra_delay: float) -> bool:
    """SIGKILL once the run has `count` evaluation rows, plus a random extra delay (mid-rollout,
    mid-update, mid-checkpoint: wherever it lands); False if the worker finished first."""
    deadline = time.monotonic() + 300
    while len(registry.evaluations(run_id)) < count:
        if worker.poll() is not None or time.monotonic() > deadline:
            return False
        time.sleep(0.02)
    return kill_at(worker, extra_delay)


def declare_lost_and_requeue(registry: Registry, run_id: str) -> None:
    """A killed worker's run turns lost once its heartbeat is stale: jump the clock past that."""
    later = datetime.now(timezone.utc) + timedelta(minutes=5)
    assert run_id in registry.mark_lost(now=later)
    assert [r.id for r in registry.requeue([run_id])] == [run_id]


def final_weights(run_dir: Path) -> dict:
    newest = checkpoints_in(run_dir)[0]
    return torch.load(newest, weights_only=True)["networks"]


def evaluation_rows(registry: Registry, run_id: str) -> list[dict]:
    return [e.to_json() for e in registry.evaluations(run_id)]


def assert_same_weights(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for net in a:
        for name, tensor in a[net].items():
            assert torch.equal(tensor, b[net][name]), f"{net}.{name} differs"


def wait_for(predicate, timeout: float = 60.0, period: float = 0.1):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(period)
    raise AssertionError("condition not reached in time")
