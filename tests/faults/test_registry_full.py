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

TMPFS_SIZE = "2m"
RUN = ("run", "--algo", "ppo", "--env", "example_1", "--frames", "2048", "--set", "eval_episodes=16")


def fill(directory: Path) -> Path:
    """Write zeros until the file system is full, in megabytes then in pages (unbuffered)."""
    filler = directory / "filler"
    with open(filler, "wb", buffering=0) as handle:
        for size in (1 << 20, 4096):
            try:
                while True:
                    handle.write(b"\0" * size)
            except OSError:
                pass
    return filler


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


if __name__ == "__main__":
    print(json.dumps(scenario(Path(sys.argv[1]))))
