"""What the fault scenarios share: one uninterrupted twin, the comparison with it, CLI processes.

Built on `tests/exact_resume.py` (enqueue, workers, kills, weights); only what that lacks is here.
"""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from exact_resume import enqueue, evaluation_rows, final_weights, train_uninterrupted
from igx.runs.checkpoints import TEMP_MARK, checkpoint_path, checkpoints_in, digest_path, serialise, sha256_of
from igx.runs.registry import Registry

SEED = 0  # what `igx run` (CLI_RUN, one seed) trains, so one twin serves every scenario
# 24 updates of 2048 frames: checkpoints at updates 10, 20 and 24, evaluations at frame 0 and every 2 updates.
OVERRIDES = {"frames": 49152, "eval_every": 4096, "eval_episodes": 32}
EVALUATION_FRAMES = list(range(0, 49153, 4096))
CLI_RUN = ("run", "--algo", "ppo", "--env", "late_explore", "--frames", "49152", "--eval-every", "4096",
           "--set", "eval_episodes=32", "--jobs", "1")  # the same group as OVERRIDES, from the CLI


@dataclass(frozen=True)
class Twin:
    group: str
    evaluations: list[dict]
    metrics: list[tuple]
    weights: dict


def train_twin(home: Path, overrides: dict) -> Twin:
    registry, run_id = new_run(home, overrides)
    train_uninterrupted(home, run_id)
    return Twin(registry.get(run_id).group, evaluation_rows(registry, run_id),
                registry.metrics(run_id), final_weights(home / "runs" / run_id))


def new_run(home: Path, overrides: dict = OVERRIDES) -> tuple[Registry, str]:
    """A queued late_explore PPO run of seed SEED in its own IGX_HOME."""
    return enqueue(home, "ppo", "late_explore", "minigrid", SEED, overrides)


def differences_from_twin(twin: Twin, registry: Registry, run_id: str, home: Path) -> list[str]:
    """What differs between a finished run and its twin ([] when it is bit-identical)."""
    run = registry.get(run_id)
    if run.status != "finished":
        return [f"status {run.status}, not finished"]
    found = []
    rows = evaluation_rows(registry, run_id)
    if [r["frames"] for r in rows] != EVALUATION_FRAMES:
        found.append(f"evaluation frames {[r['frames'] for r in rows]}")
    elif rows != twin.evaluations:
        found.append("evaluation values differ")
    if registry.metrics(run_id) != twin.metrics:
        found.append("metric rows differ")
    weights = final_weights(home / "runs" / run_id)
    if not same_weights(weights, twin.weights):
        found.append("final weights differ")
    return found


def same_weights(a: dict, b: dict) -> bool:
    import torch

    return a.keys() == b.keys() and all(
        a[net].keys() == b[net].keys() and all(torch.equal(a[net][k], b[net][k]) for k in a[net])
        for net in a)


def leftovers(run_dir: Path) -> list[str]:
    """Files a finished run must not keep: temp files of dead writes, more than two checkpoints."""
    temps = [p.name for p in run_dir.iterdir() if TEMP_MARK in p.name]
    extra = [p.name for p in checkpoints_in(run_dir)[2:]]
    return temps + extra


def cli_environment(home: Path, **extra: str) -> dict[str, str]:
    env = dict(os.environ, IGX_HOME=str(home), PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    env.pop("IGX_DATABASE_URL", None)
    env.pop("IGX_FAULT", None)
    env.update(extra)
    return env


def start_igx(home: Path, *args: str, **extra_env: str) -> subprocess.Popen:
    """`igx ARGS` as a user starts it, in its own session (a signal reaches it alone)."""
    return subprocess.Popen([sys.executable, "-m", "igx", *args], env=cli_environment(home, **extra_env),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)


def run_igx(home: Path, *args: str, timeout: float = 120, **extra_env: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "igx", *args], env=cli_environment(home, **extra_env),
                          capture_output=True, text=True, timeout=timeout)


def start_faulty_worker(home: Path, run_id: str, fault: str) -> subprocess.Popen:
    """A worker with `IGX_FAULT=fault` (igx/runs/faults.py); `start_worker` copies os.environ."""
    from exact_resume import start_worker

    os.environ["IGX_FAULT"] = fault
    try:
        return start_worker(home, run_id)
    finally:
        del os.environ["IGX_FAULT"]


def generated(examples: int = 50):
    """Hypothesis settings of the generated-input tests: no example database written into the
    working tree, no deadline (2 shared cores), fixtures reused across examples on purpose."""
    from hypothesis import HealthCheck, settings

    return settings(max_examples=examples, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


class CreatesMarker:
    """Unpickling this creates `marker`: proof that a pickle ran code, if it ever exists."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def flip(payload: bytes, offset: int, mask: int) -> bytes:
    damaged = bytearray(payload)
    damaged[offset % len(damaged)] ^= mask
    return bytes(damaged)


def plant_pickle(run_dir, frames: int, marker) -> None:
    """A checkpoint file holding an object that runs code when unpickled, with a *correct* sha256
    beside it: only weights-only loading stands between it and execution."""
    payload = serialise({"frames": frames, "payload": CreatesMarker(marker)})
    path = checkpoint_path(run_dir, frames)
    path.write_bytes(payload)
    digest_path(path).write_text(sha256_of(payload))
