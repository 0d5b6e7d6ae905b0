"""The Ray executor: every batch of queued runs becomes one Ray task, on whatever node has room.

A task runs igx's own worker (`igx.runs.worker.main`) restricted to its batch's ids, so claiming,
heartbeats, checkpoints and statuses are exactly those of local worker processes; the registry is
still the only channel. Ray's own retries are off (`max_retries=0`, `retry_exceptions=False`):
igx's resume is what continues a run, from its checkpoint (docs/decisions.md "A Ray task runs one
batch, without retries").

The interface is `LocalExecutor`'s (`start`, `running`, `forward`, `wait`), so the live display
drives both. A stop signal becomes a registry stop request plus `ray.cancel` without force: a
pending task is dropped before it claims anything, a running one is interrupted the way Ctrl-C
interrupts a local worker (its SIGINT handler sets the stop flag, it checkpoints and ends its runs
`interrupted`). Both happen on the display's next poll, not inside the signal handler, so neither
re-enters the database driver or Ray's client mid-call. The driver waits for every task: a Ray
job's tasks die with its driver.

The registry URL may hold a password, and Ray shows a task's `runtime_env` on its dashboard and in
its logs; so the URL is not in it. The driver writes it to a file only its user can read (0600),
under the storage root every node already sees (the probe proves it), and a task's environment
names only that file (`IGX_DATABASE_URL_FILE`); the file is removed when the command lets go of
Ray. A local Ray started for the command does not inherit `IGX_DATABASE_URL` either.
"""

from __future__ import annotations

import contextlib
import gc
import logging
import os
import secrets
import signal
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from igx.errors import ConfigError
from igx.runs import paths, storage
from igx.runs.executor import THREAD_VARIABLES

INSTALL_RAY = "--executor ray needs Ray: pip install 'igx[ray]'"
LOCAL_RAY = "local"  # ray.init's address for "start a Ray instance for this command"
RAY_WORKER_NICENESS_ENV = "RAY_worker_niceness"
URL_FILE_PREFIX = ".igx-registry-url-"


def import_ray():
    """The `ray` module, or the one-line ConfigError saying what to install."""
    try:
        import ray
    except ImportError as exc:
        raise ConfigError(INSTALL_RAY) from exc
    return ray


def run_batch(run_ids: list[str], threads: int) -> int:
    """The body of one Ray task: igx's worker, allowed to claim this batch's runs only.

    Ray reuses its worker processes, so what the worker changes process-wide (signal handlers,
    one log handler per run, the registry's connections) is put back or released afterwards.
    """
    from igx.runs import worker

    if os.environ.get(paths.DATABASE_URL_FILE_ENV):
        # the driver's file names this command's registry; a URL the Ray node inherited when it
        # was started (and would take precedence) may be another registry's
        os.environ.pop(paths.DATABASE_URL_ENV, None)
    handlers = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
    argv = ["--ids", ",".join(run_ids), "--batch-seeds", str(len(run_ids)), "--threads", str(threads)]
    try:
        return worker.main(argv)
    finally:
        for signum, handler in handlers.items():
            signal.signal(signum, handler)
        for run_id in run_ids:
            _close_run_log(run_id)
        gc.collect()  # the worker's registry engine, and with it its database connections


def _close_run_log(run_id: str) -> None:
    log = logging.getLogger(f"igx.run.{run_id}")
    for handler in list(log.handlers):
        log.removeHandler(handler)
        handler.close()


def batches_of(registry, run_ids: list[str], batch_seeds: int, auto_batch: bool = False) -> list[list[str]]:
    """Runs cut into batches of up to `batch_seeds` runs that train in one stack (of one batch
    key: one group, or on Minigrid one algorithm's groups on several maps), in the given order
    (`auto_batch`: the default size, lowered per environment family as local workers do)."""
    from igx.agents.config import batch_key, default_batch_for_env

    by_key: dict[str, list[str]] = {}
    envs: dict[str, str] = {}
    for run_id in run_ids:
        run = registry.get(run_id)
        key = batch_key(run.config) or run.group
        by_key.setdefault(key, []).append(run_id)
        envs[key] = run.env
    batches = []
    for key, ids in by_key.items():
        size = min(batch_seeds, default_batch_for_env(envs[key])) if auto_batch else batch_seeds
        batches += [ids[i : i + size] for i in range(0, len(ids), size)]
    return batches


def alive_nodes(ray) -> list[dict]:
    return [node for node in ray.nodes() if node.get("Alive")]


def _to_stderr(message: str) -> None:
    print(f"igx: {paths.hide_passwords(message)}", file=sys.stderr)


def write_url_file(root: Path, database_url: str) -> Path:
    """`database_url` in a new file under `root` that only this user can read or write."""
    path = root / f"{URL_FILE_PREFIX}{secrets.token_hex(8)}"
    # created 0600 in one call (O_EXCL: never an existing file), so it is never readable by others
    descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(descriptor, "w", encoding="utf-8") as handle:
        handle.write(database_url)
    return path


@contextlib.contextmanager
def hidden_from_children(name: str) -> Iterator[None]:
    """Keep environment variable `name` from the processes started inside (Ray's raylet and
    workers, for a local Ray), putting it back afterwards."""
    value = os.environ.pop(name, None)
    try:
        yield
    finally:
        if value is not None:
            os.environ[name] = value


@dataclass
class RayExecutor:
    address: str | None = None  # None: Ray's own RAY_ADDRESS, else a local Ray for this command
    batch_seeds: int = 1
    threads_per_run: int = 1
    auto_batch: bool = False  # batch_seeds is igx's default: lowered per environment family
    cpus_per_run: float = 1.0
    gpus_per_run: float = 0.0
    notify: Callable[[str], None] = _to_stderr  # one-line notices for the person at the terminal
    tasks: dict = field(default_factory=dict)  # ObjectRef -> the batch's run ids, until collected
    exit_codes: list = field(default_factory=list)
    stop_signal: int | None = None
    stop_sent: bool = False
    owns_ray: bool = False  # this command started or connected Ray, so it disconnects
    ray: object = None
    registry: object = None
    url_file: Path | None = None  # the registry URL for the tasks, removed on release

    def start(self, run_ids: list[str], database_url: str, home: Path) -> list:
        """Check the cluster and the storage, then submit one task per batch of `run_ids`."""
        from igx.runs.registry import Registry

        self.ray = ray = import_ray()
        self._connect()
        try:
            nodes = alive_nodes(ray)
            self._check_cluster(nodes, database_url)
            root = paths.ensure_dir(paths.storage_root(), what="--storage")
            storage.probe_nodes(ray, root, nodes)
            self.registry = Registry(database_url)
            task = ray.remote(run_batch)
            self.url_file = write_url_file(root, database_url)
            env = self.task_environment(self.url_file, home, root)
            slots = max(1, int(sum(node["Resources"].get("CPU", 0) for node in nodes) // max(self.cpus_per_run, 1e-9)))
            size = max(1, min(self.batch_seeds, -(-len(run_ids) // slots)))  # every slot gets work
            for batch in batches_of(self.registry, run_ids, size, self.auto_batch):
                options = dict(num_cpus=self.cpus_per_run, num_gpus=self.gpus_per_run, max_retries=0,
                               retry_exceptions=False, name=f"igx {','.join(batch)}",
                               runtime_env={"env_vars": env})
                self.tasks[task.options(**options).remote(batch, self.threads_per_run)] = batch
        except BaseException:
            self._release()
            raise
        return list(self.tasks)

    def task_environment(self, url_file: Path, home: Path, root: Path) -> dict[str, str]:
        """What the worker learns from its environment, as with the local executor, except the
        registry URL: only the file holding it (Ray displays this environment)."""
        env = {name: str(self.threads_per_run) for name in THREAD_VARIABLES}
        env.update({paths.DATABASE_URL_FILE_ENV: str(url_file), paths.HOME_ENV: str(home),
                    paths.STORAGE_ENV: str(root), "PYTHONUNBUFFERED": "1"})
        return env

    def running(self) -> bool:
        """Whether a task is pending or running; sends a forwarded stop, collects what ended."""
        self._send_stop()
        self._collect_ended(timeout=0)
        return bool(self.tasks)

    def forward(self, signum: int) -> None:
        """Remember a stop signal; the next `running()` or `wait()` passes it to the cluster."""
        if self.stop_signal is None:
            self.stop_signal = signum

    def wait(self, timeout: float | None = None) -> list[int | None]:
        """Wait for every task (at most `timeout` s), then let go of Ray if this command started it."""
        self._send_stop()
        self._collect_ended(timeout=timeout)
        left = [None] * len(self.tasks)
        if not self.tasks:
            self._release()
        return self.exit_codes + left

    def _connect(self) -> None:
        """Use the caller's Ray connection if there is one, else connect (or start a local Ray)."""
        ray = self.ray
        if ray.is_initialized():
            return
        address = self.address or os.environ.get("RAY_ADDRESS") or LOCAL_RAY
        quiet = dict(logging_level=logging.WARNING, log_to_driver=False)  # the display owns stderr
        try:
            if address == LOCAL_RAY:
                # Ray starts its workers at nice 15: on a busy machine they would starve next to
                # igx's local workers (import torch took 48 s instead of 3 with both cores loaded)
                os.environ.setdefault(RAY_WORKER_NICENESS_ENV, "0")
                with hidden_from_children(paths.DATABASE_URL_ENV):  # the tasks read the URL file
                    ray.init(address=LOCAL_RAY, include_dashboard=False, **quiet)
            else:
                ray.init(address=address, **quiet)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise ConfigError(f"cannot reach the Ray cluster at {address}: {exc}") from exc
        self.owns_ray = True

    def _check_cluster(self, nodes: list[dict], database_url: str) -> None:
        if len(nodes) > 1 and database_url.startswith("sqlite"):
            raise ConfigError(
                f"the Ray cluster has {len(nodes)} nodes but the registry is a SQLite file only this"
                " machine sees: set IGX_DATABASE_URL to a PostgreSQL database every node reaches"
            )
        for resource, wanted, flag in (("CPU", self.cpus_per_run, "--cpus-per-run"),
                                       ("GPU", self.gpus_per_run, "--gpus-per-run")):
            largest = max((node["Resources"].get(resource, 0) for node in nodes), default=0)
            if wanted > largest:
                self.notify(f"{flag} {wanted:g}: no Ray node has that many {resource}s now (largest:"
                            f" {largest:g}); the tasks wait until one joins the cluster")

    def _send_stop(self) -> None:
        if self.stop_signal is None or self.stop_sent:
            return
        self.stop_sent = True
        self.registry.request_stop([rid for batch in self.tasks.values() for rid in batch])
        for ref in self.tasks:
            self.ray.cancel(ref, force=False)  # pending: dropped; running: interrupted like Ctrl-C

    def _collect_ended(self, timeout: float | None) -> None:
        if not self.tasks:
            return
        ready, _ = self.ray.wait(list(self.tasks), num_returns=len(self.tasks), timeout=timeout)
        for ref in ready:
            batch = self.tasks.pop(ref)
            try:
                self.exit_codes.append(self.ray.get(ref))
            except self.ray.exceptions.TaskCancelledError:
                self.exit_codes.append(None)  # dropped before it claimed anything: runs stay queued
            except self.ray.exceptions.RayError as exc:
                self.exit_codes.append(None)
                self._end_orphaned_runs(batch, exc)

    def _end_orphaned_runs(self, batch: list[str], exc: Exception) -> None:
        """A task that died cannot end its runs itself. Its running runs (worker process killed,
        node gone) are lost now rather than after the 60 s heartbeat timeout; its queued ones
        (it failed before claiming: igx missing on the node, registry unreachable) are failed
        with the error. Either way `igx resume` continues them."""
        reason = f"Ray task died ({type(exc).__name__})"
        statuses = {run_id: self.registry.get(run_id).status for run_id in batch}
        # a running row whose process is gone may already *read* lost (its effective status):
        # it is recorded all the same, with the reason
        lost = [run_id for run_id, status in statuses.items() if status in ("running", "lost", "stalled")]
        for run_id in lost:
            self.registry.set_status(run_id, "lost", message=reason)
        if lost:
            self.notify(f"{reason}: runs {', '.join(lost)} are lost; `igx resume` continues them")
        for run_id in (run_id for run_id, status in statuses.items() if status == "queued"):
            self.registry.set_status(run_id, "failed", error=f"{reason} before training: {exc}")

    def _release(self) -> None:
        if self.url_file is not None:
            self.url_file.unlink(missing_ok=True)
            self.url_file = None
        if self.registry is not None:
            self.registry.close()
            self.registry = None
        if self.owns_ray:
            self.ray.shutdown()
            self.owns_ray = False
