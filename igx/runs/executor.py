"""Executors decide where workers run. The local one starts worker processes on this machine.

Every worker is the same program (``python -m igx.runs.worker``); it learns what to train from the
registry, so the executor only says which queued runs a worker may claim and how many threads it
may use.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


@dataclass
class LocalExecutor:
    jobs: int
    batch_seeds: int = 1
    threads_per_run: int = 1
    auto_batch: bool = False  # batch_seeds is igx's default: workers lower it for ViZDoom
    log_dir: Path | None = None
    processes: list[subprocess.Popen] = field(default_factory=list)

    def worker_environment(self, database_url: str, home: Path) -> dict[str, str]:
        env = dict(os.environ)
        env.update({name: str(self.threads_per_run) for name in THREAD_VARIABLES})
        env["IGX_DATABASE_URL"] = database_url
        env["IGX_HOME"] = str(home)
        env.setdefault("PYTHONUNBUFFERED", "1")
        return env

    def start(self, run_ids: list[str], database_url: str, home: Path) -> list[subprocess.Popen]:
        """Start min(jobs, runs) workers that may claim any of `run_ids`."""
        count = max(0, min(self.jobs, -(-len(run_ids) // self.batch_seeds)))
        env = self.worker_environment(database_url, home)
        log_dir = self.log_dir or home / "workers"
        log_dir.mkdir(parents=True, exist_ok=True)
        stamp = time.strftime("%Y%m%dT%H%M%S")
        for index in range(count):
            log = open(log_dir / f"{stamp}-{os.getpid()}-{index}.log", "ab")
            command = [sys.executable, "-m", "igx.runs.worker", "--ids", ",".join(run_ids),
                       "--batch-seeds", str(self.batch_seeds), "--threads", str(self.threads_per_run)]
            command += ["--auto-batch"] if self.auto_batch else []
            self.processes.append(subprocess.Popen(command, env=env, stdout=log, stderr=subprocess.STDOUT,
                                                   stdin=subprocess.DEVNULL))
            log.close()
        return self.processes

    def running(self) -> bool:
        return any(p.poll() is None for p in self.processes)

    def forward(self, signum: int) -> None:
        """Pass a stop signal to every live worker: each checkpoints and exits."""
        for process in self.processes:
            if process.poll() is None:
                try:
                    process.send_signal(signum)
                except ProcessLookupError:
                    pass

    def wait(self, timeout: float | None = None) -> list[int | None]:
        deadline = None if timeout is None else time.monotonic() + timeout
        for process in self.processes:
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
            try:
                process.wait(remaining)
            except subprocess.TimeoutExpired:
                pass
        return [p.poll() for p in self.processes]


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
