"""The full-disk scenario, run as `unshare --mount --propagation private python -m faults.disk_full
WORKDIR` (root, as the tests are): a tmpfs of its own is the run's storage, so filling it up harms
nothing else and vanishes with the namespace.

A worker trains until its first checkpoint (update 10) is recorded; then the disk is filled, so its
next checkpoint write fails; then the filler is deleted (space is back) and the run is resumed to
the end. What happened is printed as JSON; the run's final files are copied to WORKDIR/home/runs
for the test to compare with the uninterrupted twin.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

from exact_resume import start_worker, wait_for
from faults.harness import new_run
from igx.runs.checkpoints import TEMP_MARK, checkpoints_in, read_checkpoint, recorded_digest

TMPFS_SIZE = "64m"
FIRST_CHECKPOINT_FRAMES = 20480


def fill(directory: Path) -> Path:
    """Write zeros until the file system says it is full, in megabytes then in pages (unbuffered,
    so nothing is left to fail at close)."""
    filler = directory / "filler"
    with open(filler, "wb", buffering=0) as handle:
        for size in (1 << 20, 4096):
            try:
                while True:
                    handle.write(b"\0" * size)
            except OSError:
                pass
    return filler


def previous_checkpoint_is_valid(run_dir: Path) -> bool:
    kept = checkpoints_in(run_dir)
    return len(kept) == 1 and read_checkpoint(kept[0], recorded_digest(kept[0]))["frames"] == FIRST_CHECKPOINT_FRAMES


def scenario(workdir: Path) -> dict:
    storage = workdir / "storage"
    storage.mkdir(parents=True)
    subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={TMPFS_SIZE}", "igx-full-disk", str(storage)], check=True)
    os.environ["IGX_STORAGE"] = str(storage)  # workers inherit it: run directories on the tmpfs
    home = workdir / "home"
    registry, run_id = new_run(home)
    worker = start_worker(home, run_id)
    wait_for(lambda: registry.get(run_id).checkpoint_frames == FIRST_CHECKPOINT_FRAMES or worker.poll() is not None,
             timeout=300, period=0.02)
    filler = fill(storage)
    failed_with = worker.wait(timeout=300)
    failed = registry.get(run_id)
    report = {"run_id": run_id, "exit_code": failed_with, "status": failed.status, "error": failed.error,
              "previous_valid": previous_checkpoint_is_valid(storage / run_id),
              "temps": [p.name for p in (storage / run_id).iterdir() if TEMP_MARK in p.name]}
    filler.unlink()  # space is back
    report["requeued"] = [run.id for run in registry.requeue([run_id])] == [run_id]
    report["resumed_exit_code"] = start_worker(home, run_id).wait(timeout=600)
    shutil.copytree(storage / run_id, home / "runs" / run_id)
    return report


if __name__ == "__main__":
    print(json.dumps(scenario(Path(sys.argv[1]))))
