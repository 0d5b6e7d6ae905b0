"""Storage faults in real runs: a disk that fills up mid-run (a tmpfs of the test's own) fails the run
with a clear error, keeps the previous checkpoint valid, and the run resumes exactly once space is
back; a damaged or pickled newest checkpoint is caught, reported in the run's log, and the run
resumes from the one before (or restarts, saying so) and still ends identical to its twin."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from exact_resume import declare_lost_and_requeue, start_worker
from faults.harness import cli_environment, differences_from_twin, flip, new_run, plant_pickle, start_faulty_worker
from igx.runs.checkpoints import checkpoints_in

pytestmark = [pytest.mark.slow, pytest.mark.faults, pytest.mark.timeout(900)]


def test_a_full_disk_fails_the_run_clearly_and_it_resumes_once_space_is_back(tmp_path, twin, fault_table):
    as_root = [] if os.geteuid() == 0 else ["--map-root-user"]
    command = ["unshare", "--mount", "--propagation", "private", *as_root,
               sys.executable, "-m", "faults.disk_full", str(tmp_path)]
    done = subprocess.run(command, env=cli_environment(tmp_path), capture_output=True, text=True, timeout=800)
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    from igx.runs.registry import Registry

    registry = Registry(f"sqlite:///{tmp_path / 'home' / 'registry.db'}")
    differences = differences_from_twin(twin, registry, report["run_id"], tmp_path / "home")
    failed_clearly = (report["exit_code"] == 1 and report["status"] == "failed"
                      and "No space left on device" in report["error"] and "Traceback" not in report["error"])
    fault_table.record("disk full during a checkpoint write", 1,
                       int(failed_clearly and report["previous_valid"] and not differences),
                       "failed clearly, previous checkpoint valid, resumed exactly")
    assert failed_clearly, report
    assert report["error"].startswith("cannot write checkpoint ") and \
        "the run can resume from its checkpoint at 20480 frames" in report["error"], report["error"]
    assert report["previous_valid"] and report["temps"] == [], report
    assert report["requeued"] and report["resumed_exit_code"] == 0, report
    assert differences == []


def bit_flip_newest(run_dir, marker):
    newest = checkpoints_in(run_dir)[0]
    newest.write_bytes(flip(newest.read_bytes(), 5000, 4))
    return "is corrupt: its sha256 differs"


def truncate_newest(run_dir, marker):
    newest = checkpoints_in(run_dir)[0]
    newest.write_bytes(newest.read_bytes()[:1000])
    return "is corrupt: its sha256 differs"


def pickle_newest(run_dir, marker):
    newest = checkpoints_in(run_dir)[0]
    newest.unlink()
    plant_pickle(run_dir, int(newest.stem.split("-")[1]), marker)
    return "cannot be loaded safely"


def damage_both(run_dir, marker):
    for path in checkpoints_in(run_dir):
        path.write_bytes(b"rot")
    return "no valid checkpoint left; restarting the run from the beginning"


DAMAGES = {"bit-flipped checkpoint": bit_flip_newest, "truncated checkpoint": truncate_newest,
           "pickled-object checkpoint": pickle_newest, "every checkpoint damaged": damage_both}


@pytest.mark.parametrize("kind", DAMAGES)
def test_a_damaged_checkpoint_is_caught_and_the_run_still_ends_exactly(tmp_path, twin, kind, fault_table):
    home, marker = tmp_path / "home", tmp_path / "the-pickle-ran"
    registry, run_id = new_run(home)
    # dies writing the final checkpoint: checkpoints of updates 10 and 20 are on disk
    assert start_faulty_worker(home, run_id, "checkpoint_write:3").wait(timeout=600) == -9
    run_dir = home / "runs" / run_id
    assert len(checkpoints_in(run_dir)) == 2
    reported = DAMAGES[kind](run_dir, marker)
    declare_lost_and_requeue(registry, run_id)
    resumed = start_worker(home, run_id).wait(timeout=600)
    log = (run_dir / "log.txt").read_text()
    differences = differences_from_twin(twin, registry, run_id, home)
    caught = resumed == 0 and reported in log and not marker.exists()
    fault_table.record(f"{kind}, in a real run", 1, int(caught and not differences),
                       "reported in the run's log, resumed exactly")
    assert resumed == 0
    assert reported in log
    assert not marker.exists()
    assert differences == []
