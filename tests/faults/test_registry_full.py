"""A registry on a full disk: a write fails as `RegistryFull` (one line naming the file and the free
space, exit status 1, not a traceback), nothing half-written is left, and it works again once space
is back (the failed write left nothing half-done; the next one succeeds).

The disk is a real one that really fills: a small tmpfs of the test's own, mounted in a private
mount namespace (`unshare --mount`, as root: the tests run as root), so filling it harms nothing
else and it vanishes with the namespace. SQLite then fails with SQLITE_FULL because write(2) says
ENOSPC, as on a full disk in production (PRAGMA max_page_count would only imitate that).

The scenario runs in the namespace as `python -m faults.test_registry_full WORKDIR` and prints
what happened as JSON; the test judges it.
"""

from __future__ import annotations

import json
import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from faults.disk_full import fill  # zeros until the file system says it is full

TMPFS_SIZE = "2m"
RUN = ("run", "--algo", "ppo", "--env", "example_1", "--frames", "2048", "--set", "eval_episodes=16")


def scenario(workdir: Path) -> dict:
    from clitools import igx
    from igx.agents.config import resolve
    from igx.runs.db import RegistryFull
    from igx.runs.records import NewRun
    from igx.runs.registry import Registry

    home = workdir / "home"
    home.mkdir(parents=True)
    subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={TMPFS_SIZE}", "igx-full-registry", str(home)], check=True)
    os.environ["IGX_HOME"] = str(home)
    report = {"created": igx("ls").exit_code}  # a new, empty registry
    filler = fill(home)
    cli = igx(*RUN)
    report.update(exit_code=cli.exit_code, output=cli.output)
    resolved = resolve("ppo", "example_1", "graph", {"frames": 2048})
    new = NewRun(resolved.group, "ppo", "example_1", 0, 2048, {**resolved.config, "seed": 0})
    with Registry() as registry:  # what a worker sees: the class it catches
        try:
            registry.add_runs([new])
            report["api"] = "no error"
        except RegistryFull as exc:
            report["api"] = f"RegistryFull: {exc}"
    filler.unlink()  # space is back
    with sqlite3.connect(home / "registry.db") as check:
        report["integrity"] = check.execute("PRAGMA integrity_check").fetchone()[0]
    report["runs_after_failure"] = json.loads(igx("ls", "--json").stdout)
    with Registry() as registry:
        report["added_after_space"] = [run.status for run in registry.add_runs([new])]
    report["runs_after_space"] = [run["status"] for run in json.loads(igx("ls", "--json").stdout)]
    return report


def test_a_full_registry_disk_is_one_line_exit_1_and_recovers_once_space_is_back(tmp_path):
    as_root = [] if os.geteuid() == 0 else ["--map-root-user"]
    command = ["unshare", "--mount", "--propagation", "private", *as_root,
               sys.executable, "-m", "faults.test_registry_full", str(tmp_path)]
    environment = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    environment.pop("IGX_DATABASE_URL", None)
    done = subprocess.run(command, env=environment, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    registry = tmp_path / "home" / "registry.db"
    assert report["created"] == 0
    assert report["exit_code"] == 1, report["output"]
    lines = report["output"].strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in report["output"], report["output"]
    assert lines[0].startswith(f"error: registry {registry}: the disk is full (") and " free), " in lines[0]
    assert lines[0].endswith("; free space, then igx resume"), lines[0]
    assert report["api"].startswith(f"RegistryFull: registry {registry}: the disk is full"), report["api"]
    assert report["integrity"] == "ok" and report["runs_after_failure"] == []  # nothing half-written
    assert report["added_after_space"] == ["queued"] and report["runs_after_space"] == ["queued"]


def worker_scenario(workdir: Path) -> dict:
    """A worker training when the registry's disk fills up: it stops with one line in its log
    and exit status 1; its run reads lost (its process is gone) and, once space is back, resumes
    to the end exactly (the checkpoint it may have written meanwhile is not in the registry, so
    it is never loaded: the registry is behind it, not the other way round)."""
    from exact_resume import start_worker, wait_for
    from faults.harness import new_run

    home = workdir / "home"
    home.mkdir(parents=True)
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=8m", "igx-full-registry", str(home)], check=True)
    disk = workdir / "disk"  # checkpoints on a disk with room; the registry is copied there at the end
    os.environ["IGX_STORAGE"] = str(disk / "runs")
    registry, run_id = new_run(home)
    worker = start_worker(home, run_id)
    wait_for(lambda: registry.get(run_id).checkpoint_frames == 20480 or worker.poll() is not None,
             timeout=300, period=0.02)
    filler = fill(home)
    _, err = worker.communicate(timeout=300)
    report = {"run_id": run_id, "exit_code": worker.returncode, "stderr": err.decode()}
    filler.unlink()
    report["status_after"] = registry.get(run_id).status
    report["requeued"] = [run.id for run in registry.requeue([run_id])] == [run_id]
    report["resumed_exit"] = start_worker(home, run_id).wait(timeout=300)
    with sqlite3.connect(home / "registry.db") as source, sqlite3.connect(disk / "registry.db") as copy:
        source.backup(copy)  # the tmpfs goes with the namespace: the test judges this copy
    return report


@pytest.mark.slow  # trains a run twice: in the fault suite (`pytest -m faults`)
@pytest.mark.faults
def test_a_worker_whose_registry_disk_fills_stops_in_one_line_and_resumes_exactly(tmp_path, twin, fault_table):
    from faults.harness import differences_from_twin
    from igx.runs.registry import Registry

    as_root = [] if os.geteuid() == 0 else ["--map-root-user"]
    command = ["unshare", "--mount", "--propagation", "private", *as_root,
               sys.executable, "-m", "faults.test_registry_full", str(tmp_path), "worker"]
    environment = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    environment.pop("IGX_DATABASE_URL", None)
    done = subprocess.run(command, env=environment, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    failed_lines = [line for line in report["stderr"].splitlines() if "failed:" in line]
    found = []
    if report["exit_code"] != 1:
        found.append(f"worker exit {report['exit_code']}")
    if not any("the disk is full" in line for line in failed_lines):
        found.append(f"no one-line reason: {report['stderr'][-800:]}")
    if report["status_after"] != "lost" or not report["requeued"] or report["resumed_exit"] != 0:
        found.append(f"not resumable: {report}")
    disk = tmp_path / "disk"
    found += differences_from_twin(twin, Registry(f"sqlite:///{disk / 'registry.db'}"), report["run_id"], disk)
    fault_table.record("registry disk full while a worker trains", 1, int(not found),
                       "worker: one line, exit 1; run lost, then resumed")
    assert found == []


if __name__ == "__main__":
    chosen = worker_scenario if sys.argv[2:] == ["worker"] else scenario
    print(json.dumps(chosen(Path(sys.argv[1]))))
