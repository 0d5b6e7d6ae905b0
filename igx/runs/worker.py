"""The worker process: claims runs from the registry, trains them, records everything there.

Started by an executor as ``python -m igx.runs.worker --ids ID,ID,...``; the ids only restrict
which queued runs it may claim. Its configuration comes from the registry, never from argv.
Exit codes: 0 all claimed runs finished, 1 a run failed, 130 SIGINT, 143 SIGTERM (after
checkpointing every run it held).
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
import traceback

EXIT_OK, EXIT_FAILED, EXIT_SIGINT, EXIT_SIGTERM = 0, 1, 130, 143


class StopFlag:
    """Set by a signal or by a stop request seen in a heartbeat; read between updates."""

    def __init__(self):
        self.event = threading.Event()
        self.exit_code = EXIT_OK

    def set(self, exit_code: int) -> None:
        if not self.event.is_set():
            self.exit_code = exit_code
        self.event.set()

    def __call__(self) -> bool:
        return self.event.is_set()


def install_signal_handlers(flag: StopFlag) -> None:
    signal.signal(signal.SIGINT, lambda *_: flag.set(EXIT_SIGINT))
    signal.signal(signal.SIGTERM, lambda *_: flag.set(EXIT_SIGTERM))


class Heartbeat(threading.Thread):
    """Every HEARTBEAT_SECONDS: tell the registry these runs are alive; watch for stop requests."""

    def __init__(self, registry, run_ids, worker, members, flag: StopFlag, period: float):
        super().__init__(daemon=True)
        self.registry, self.run_ids, self.worker = registry, run_ids, worker
        self.members, self.flag, self.period = members, flag, period
        self.done = threading.Event()

    def run(self) -> None:
        while not self.done.wait(self.period):
            frames = {rid: m.trainer.frames for rid, m in zip(self.run_ids, self.members)}
            try:
                if self.registry.heartbeat(self.run_ids, self.worker, frames):
                    self.flag.set(EXIT_OK)  # a requested stop is a clean interruption
            except Exception:  # a missed beat is retried next period; staleness is judged at 60 s
                logging.getLogger("igx.worker").exception("heartbeat failed")


def run_logger(run_id: str, path) -> logging.Logger:
    log = logging.getLogger(f"igx.run.{run_id}")
    log.setLevel(logging.INFO)
    if not log.handlers:
        path.parent.mkdir(parents=True, exist_ok=True)
        handler = logging.FileHandler(path)
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
        log.addHandler(handler)
    return log


def train_batch(registry, runs, worker, flag: StopFlag) -> str:
    """Train one claimed batch (runs of one group) in lockstep; returns its final status."""
    from igx.agents.loop import Member, train_cohort
    from igx.agents.trainer import Trainer
    from igx.runs.checkpoints import RegistryCheckpointer
    from igx.runs.paths import run_dir
    from igx.runs.registry import HEARTBEAT_SECONDS
    from igx.runs.sink import RegistrySink

    members, logs = [], []
    for run in runs:
        directory = run_dir(run.id)
        log = run_logger(run.id, directory / "log.txt")
        registry.set_log_path(run.id, str(directory / "log.txt"))
        log.info("claimed by %s pid %d (attempt %d)", worker.host, worker.pid, run.attempts)
        members.append(Member(Trainer(run.config, run.seed), RegistrySink(registry, run.id, log),
                              RegistryCheckpointer(registry, run.id, directory, log)))
        logs.append(log)
    beat = Heartbeat(registry, [r.id for r in runs], worker, members, flag, HEARTBEAT_SECONDS)
    beat.start()
    try:
        outcome = train_cohort(members, flag)
    finally:
        beat.done.set()
        for member in members:
            member.trainer.close()  # ViZDoom engines are child processes
    for run, member, log in zip(runs, members, logs):
        member.sink.flush()
        registry.set_status(run.id, outcome, message=f"{outcome} at {member.trainer.frames} frames")
        log.info("%s at %d frames", outcome, member.trainer.frames)
    return outcome


def fail_batch(registry, runs, error: str) -> None:
    for run in runs:
        registry.set_status(run.id, "failed", error=error)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m igx.runs.worker")
    parser.add_argument("--ids", default="", help="comma-separated run ids this worker may claim")
    parser.add_argument("--batch-seeds", type=int, default=1, help="most runs of one group trained together")
    parser.add_argument("--auto-batch", action="store_true",
                        help="the user left --batch-seeds at its default: lower it per environment family")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args(argv)

    import torch

    torch.set_num_threads(args.threads)
    # Adam's moments decay into denormals on units whose gradient stays zero, and x86 is slow on
    # them (about 18% of an update); flushing them to zero left every parameter bit-identical in
    # igx bench's A/B runs. Tests run the same way (tests/conftest.py).
    torch.set_flush_denormal(True)
    from igx.allocator import keep_freed_memory

    keep_freed_memory()  # an update's few-MB tensors are reused, not page-faulted in each step
    from igx.runs.records import WorkerIdentity
    from igx.runs.registry import Registry

    flag = StopFlag()
    install_signal_handlers(flag)
    worker = WorkerIdentity.current()
    allowed = [i for i in args.ids.split(",") if i] or None
    with Registry() as registry:
        exit_code = claim_and_train(registry, worker, allowed, args.batch_seeds, flag, args.auto_batch)
    return flag.exit_code if flag.exit_code != EXIT_OK else exit_code


def claim_and_train(registry, worker, allowed: list[str] | None, batch_seeds: int, flag: StopFlag,
                    auto_batch: bool = False) -> int:
    """Claim batches until none is left (or a stop); a failing batch is recorded and we go on."""
    from igx.agents.config import default_batch_for_env

    exit_code = EXIT_OK
    limit_for_env = default_batch_for_env if auto_batch else None
    while not flag():
        runs = registry.claim(worker, run_ids=allowed, limit=batch_seeds, limit_for_env=limit_for_env)
        if not runs:
            break
        try:
            train_batch(registry, runs, worker, flag)
        except Exception as exc:
            fail_batch(registry, runs, failure_text(exc))
            exit_code = EXIT_FAILED
    return exit_code


def failure_text(exc: Exception) -> str:
    """The run's recorded error: a user-facing error's own line (a full disk, a checkpoint that
    cannot be written), else the traceback of what is a bug."""
    from igx.errors import IgxError

    return str(exc) if isinstance(exc, IgxError) else traceback.format_exc(limit=20)


if __name__ == "__main__":
    sys.exit(main())
