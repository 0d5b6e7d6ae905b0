"""Where run directories (checkpoints, logs) live, and whether every worker can reach them.

`igx run --storage PATH` chooses the root for one command: it goes to the workers through their
environment (`IGX_STORAGE`, read by `paths.run_dir`). With Ray the path must be on a file system
every node mounts at the same place; `probe_nodes` proves it with a file the driver writes and a
tiny task on each node reads and answers beside it, before any training starts.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Iterator
from pathlib import Path

from igx.errors import ConfigError
from igx.runs import paths

PROBE_PREFIX = ".igx-storage-probe-"
PROBE_TIMEOUT_SECONDS = 120.0  # a node may first have to start a Python worker


def resolve(option: Path | str | None) -> Path:
    """The storage root for a command: `--storage`, else `$IGX_STORAGE`, else `<igx_home>/runs`."""
    return Path(option).expanduser().resolve() if option else paths.storage_root()


@contextlib.contextmanager
def storage_for_command(root: Path) -> Iterator[Path]:
    """Make `root` the storage of this process and of every worker it starts, until the end."""
    paths.ensure_dir(root, what="--storage")
    previous = os.environ.get(paths.STORAGE_ENV)
    os.environ[paths.STORAGE_ENV] = str(root)
    try:
        yield root
    finally:
        if previous is None:
            os.environ.pop(paths.STORAGE_ENV, None)
        else:
            os.environ[paths.STORAGE_ENV] = previous


def check_checkpoints_reachable(registry, run_ids: list[str], root: Path) -> None:
    """Refuse to resume a run whose checkpoints were written under another storage root: its
    workers would not find them and would silently train it again from the start."""
    for run_id in run_ids:
        run = registry.get(run_id)
        if run.checkpoint is None or (root / run.id).is_dir():
            continue
        elsewhere = Path(run.checkpoint).parent.parent
        if elsewhere != root:
            raise ConfigError(
                f"run {run.id} has its checkpoints under {elsewhere}, not under this command's"
                f" storage {root}: pass --storage {elsewhere} (or set {paths.STORAGE_ENV})"
            )


def answer_probe(probe: str, token: str, reply: str) -> str | None:
    """Runs on one node: None when it reads the driver's probe and can write beside it, else why."""
    try:
        seen = Path(probe).read_text(encoding="ascii")
    except OSError as exc:
        return f"cannot read {probe} ({exc.strerror or exc})"
    if seen != token:
        return f"sees another {probe} (a different file system mounted at the same path)"
    try:
        Path(reply).write_text(token, encoding="ascii")
    except OSError as exc:
        return f"cannot write under the storage path ({exc.strerror or exc})"
    return None


def probe_nodes(ray, root: Path, nodes: list[dict]) -> None:
    """ConfigError unless every node in `nodes` (ray.nodes() entries) shares `root` with us."""
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    token = secrets.token_hex(16)
    probe = root / f"{PROBE_PREFIX}{token}"
    probe.write_text(token, encoding="ascii")
    replies = {node["NodeID"]: root / f"{probe.name}-{node['NodeID'][:12]}" for node in nodes}
    task = ray.remote(answer_probe)
    try:
        pending = {
            node["NodeID"]: task.options(
                num_cpus=0,  # runs even where every CPU is busy training
                max_retries=0,
                scheduling_strategy=NodeAffinitySchedulingStrategy(node["NodeID"], soft=False),
            ).remote(str(probe), token, str(replies[node["NodeID"]]))
            for node in nodes
        }
        for node in nodes:
            problem = _answer(ray, pending[node["NodeID"]])
            if problem is None and not _reads_back(replies[node["NodeID"]], token):
                problem = "writes files there that this machine does not see"
            if problem is not None:
                raise ConfigError(
                    f"storage {root} is not shared with Ray node {describe(node)}: it {problem};"
                    " pass --storage a path every node mounts (a shared file system)"
                )
    finally:
        for path in (probe, *replies.values()):
            path.unlink(missing_ok=True)


def describe(node: dict) -> str:
    return f"{node.get('NodeManagerHostname', '?')} ({node.get('NodeManagerAddress', '?')})"


def _answer(ray, ref) -> str | None:
    try:
        return ray.get(ref, timeout=PROBE_TIMEOUT_SECONDS)
    except ray.exceptions.GetTimeoutError:
        return f"did not answer the storage probe within {PROBE_TIMEOUT_SECONDS:.0f} s"
    except ray.exceptions.RayError as exc:
        return f"failed the storage probe ({type(exc).__name__})"


def _reads_back(reply: Path, token: str) -> bool:
    try:
        return reply.read_text(encoding="ascii") == token
    except OSError:
        return False
