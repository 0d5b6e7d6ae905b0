"""The worker process: claims runs from the registry, trains them, records everything there.

Started by an executor as ``python -m igx.runs.worker --ids ID,ID,...``; the ids only restrict
which queued runs it may claim. Its configuration comes from the registry, never from argv.
Exit codes: 0 all claimed runs finished, 1 a run failed, 130 SIGINT, 143 SIGTERM (after
checkpointing every run it held).
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading
import time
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
    """Every HEARTBEAT_SECONDS: tell the registry the runs still held are alive and how far they
    are; watch for runs whose claim is gone. Not a daemon: the worker stops and joins it before it
    exits, so no thread is inside the database driver while the interpreter shuts down (CPython
    can abort then)."""

    def __init__(self, claims: "ClaimedRegistry", training_runs, period: float):
        super().__init__(name="igx-heartbeat")
        self.claims, self.training_runs, self.period = claims, training_runs, period
        self.done = threading.Event()
        self.gone: set[str] = set()  # claims lost, seen by a beat: the loop drops them next
        self.progress = {run.key: ProgressClock(run.trainer.frames) for run in training_runs}

    def run(self) -> None:
        while not self.done.wait(self.period):
            self.beat()

    def beat(self) -> None:
        from igx.runs.heartbeats import Progress

        report = {}
        for run in self.training_runs:
            clock = self.progress[run.key]
            clock.observe(run.trainer.frames)
            report[run.key] = Progress(run.trainer.frames, clock.longest_gap)
        try:
            self.gone |= self.claims.heartbeat(report).gone
        except Exception:  # a missed beat is retried next period; staleness is judged at 60 s
            logging.getLogger("igx.worker").exception("heartbeat failed")

    def stop(self) -> None:
        self.done.set()
        self.join()


class ProgressClock:
    """When a run's frames last moved, and the longest wait between two moves so far: the stall
    limit of the run is a generous multiple of it (liveness.py)."""

    def __init__(self, frames: int):
        self.frames, self.moved_at, self.longest_gap = frames, time.monotonic(), 0.0

    def observe(self, frames: int) -> None:
        now = time.monotonic()
        if frames != self.frames:
            self.longest_gap = max(self.longest_gap, now - self.moved_at)
            self.frames, self.moved_at = frames, now


def run_logger(run_id: str, path) -> logging.Logger:
    log = logging.getLogger(f"igx.run.{run_id}")
    log.setLevel(logging.INFO)
    if not log.handlers:
        path.parent.mkdir(parents=True, exist_ok=True)
        handler = logging.FileHandler(path)
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
        log.addHandler(handler)
    return log


def train_claimed_group(registry, runs, worker, flag: StopFlag) -> int:
    """Train the runs one claim took (seeds of one group, or of groups of one batch key) in
    lockstep; returns their exit code.

    Every write goes through the group's claims (`ClaimedRegistry`): a run whose claim is gone
    (requeued, taken over, deleted) leaves the group at the next update boundary, and nothing more
    is written or saved for it, while the other seeds train on."""
    from igx.agents.loop import Requests, TrainingRun, train_group
    from igx.agents.trainer import Trainer
    from igx.runs.checkpoints import RegistryCheckpointer
    from igx.runs.claims import ClaimedRegistry
    from igx.runs.paths import run_dir
    from igx.runs.liveness import HEARTBEAT_SECONDS
    from igx.runs.sink import RegistrySink

    claims = ClaimedRegistry(registry, runs)
    training_runs, logs = [], {}
    for run in runs:
        directory = run_dir(run.id)
        log = logs[run.id] = run_logger(run.id, directory / "log.txt")
        claims.set_log_path(run.id, str(directory / "log.txt"))
        log.info("claimed by %s pid %d (attempt %d)", worker.host, worker.pid, run.attempts)
        checkpointer = RegistryCheckpointer(claims, run.id, directory, log, attempt=run.attempts)
        sink = RegistrySink(claims, run.id, log, last_eval_return=run.last_eval_return)
        training_runs.append(TrainingRun(Trainer(run.config, run.seed), sink, checkpointer, run.id))
    beat = Heartbeat(claims, training_runs, HEARTBEAT_SECONDS)

    def look() -> Requests:
        asked = claims.stop_requests()
        return Requests(stop=frozenset(asked.stop), gone=frozenset(asked.gone | beat.gone))

    def ended(training_run, outcome: str) -> None:  # recorded at once: `igx ls` shows a stopped seed stopped
        end_run(claims, training_run, outcome, logs[training_run.key])
        claims.release(training_run.key)  # no more heartbeats for it

    beat.start()
    try:
        train_group(training_runs, flag, look, ended)
    finally:
        beat.stop()
        for training_run in training_runs:
            training_run.trainer.close()  # ViZDoom engines are child processes
    return EXIT_OK


def end_run(claims, training_run, outcome: str, log) -> None:
    """Record a run's outcome through its claim; a run whose claim is gone is left untouched."""
    from igx.agents.loop import GONE
    from igx.runs.records import ClaimLost

    if outcome != GONE:
        try:
            training_run.sink.flush()
            # the row's frames are the trainer's: a run resumed from a checkpoint at its full budget
            # ends without an update, and a heartbeat sent before the checkpoint loaded said 0
            frames = training_run.trainer.frames
            claims.update_progress(training_run.key, frames=frames)
            claims.set_status(training_run.key, outcome, message=f"{outcome} at {frames} frames")
            log.info("%s at %d frames", outcome, frames)
            return
        except ClaimLost:
            pass
    log.warning("the claim on this run is gone (requeued, taken over or deleted): stopped at %d frames"
                " without touching its files", training_run.trainer.frames)


def fail_claimed_group(registry, runs, error: str) -> None:
    """Record the failure of the runs one claim took where the registry still takes writes (a
    full disk may not)."""
    from igx.runs.claims import ClaimedRegistry
    from igx.runs.records import ClaimLost

    claims = ClaimedRegistry(registry, runs)
    for run in runs:
        try:
            claims.set_status(run.id, "failed", error=error)
        except ClaimLost:
            pass
        except Exception:  # the registry itself is failing: the run reads lost once we are gone
            logging.getLogger("igx.worker").exception("cannot record the failure of run %s", run.id)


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
    # them. The tests flush them as the workers do (tests/conftest.py), so every exactness test
    # holds under it (docs/decisions.md "Workers flush denormals").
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
    """Claim groups of runs until none is left (or a stop); a failing group is recorded and we
    go on."""
    from igx.agents.config import batch_key, default_batch_for_env
    from igx.errors import RegistryError

    exit_code = EXIT_OK
    limit_for_env = default_batch_for_env if auto_batch else None
    while not flag():
        runs = registry.claim(worker, run_ids=allowed, limit=batch_seeds, limit_for_env=limit_for_env,
                              batch_key=batch_key)
        if not runs:
            break
        try:
            train_claimed_group(registry, runs, worker, flag)
        except Exception as exc:
            fail_claimed_group(registry, runs, failure_text(exc))
            logging.getLogger("igx.worker").error("runs %s failed: %s", ",".join(r.id for r in runs),
                                                  last_line(failure_text(exc)))
            exit_code = EXIT_FAILED
            if isinstance(exc, RegistryError):  # the registry takes no writes (a full disk): claim no more
                break
    return exit_code


def last_line(text: str) -> str:
    lines = [line for line in text.strip().splitlines() if line.strip()]
    return lines[-1] if lines else text


def failure_text(exc: Exception) -> str:
    """The run's recorded error: a user-facing error's own line (a full disk, a checkpoint that
    cannot be written), else the traceback of what is a bug."""
    from igx.errors import IgxError

    return str(exc) if isinstance(exc, IgxError) else traceback.format_exc(limit=20)


def exit_now(code: int) -> None:
    """End the process once everything is written and every thread of ours is joined, without
    the interpreter's shutdown: native threads (torch's pools, a ViZDoom engine's pipes) that are
    still around then can make CPython abort (SIGABRT) after the runs were recorded."""
    logging.shutdown()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    exit_now(main())
