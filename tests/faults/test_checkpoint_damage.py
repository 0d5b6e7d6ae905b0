"""Storage faults, fast (default suite): a bit-flipped or truncated checkpoint is caught by its
sha256 before torch.load ever sees it, and the previous one is used (or the run restarts, saying
so); a pickle is refused and never runs; a write that fails leaves the previous checkpoint valid."""

from __future__ import annotations

import logging
import multiprocessing
import pickle
import random

import pytest
import torch

from faults.children import save_under_file_size_limit
from faults.harness import CreatesMarker, flip, plant_pickle
from igx.runs import checkpoints
from igx.runs.checkpoints import (CheckpointError, RegistryCheckpointer, checkpoint_path, checkpoints_in,
                                  digest_path, read_checkpoint, recorded_digest)
from igx.runs.records import NewRun
from igx.runs.registry import Registry

pytestmark = pytest.mark.faults


def state_at(frames: int) -> dict:
    return {"frames": frames, "weights": torch.arange(4096, dtype=torch.float32) + frames}


@pytest.fixture
def checkpointer(tmp_path, caplog):
    caplog.set_level(logging.WARNING, logger="igx.test.checkpoints")
    registry = Registry(f"sqlite:///{tmp_path / 'registry.db'}")
    (run,) = registry.add_runs([NewRun("g", "ppo", "late_explore", 0, 8192, {})])
    saver = RegistryCheckpointer(registry, run.id, tmp_path / "runs" / run.id,
                                 logging.getLogger("igx.test.checkpoints"))
    saver.save(state_at(2048), 2048)
    saver.save(state_at(4096), 4096)
    yield saver
    registry.close()


@pytest.fixture
def loads(monkeypatch):
    """Counts what reaches torch.load: a corrupt file must be stopped before it."""
    seen = []
    real = torch.load

    def counting_load(source, *args, **kwargs):
        seen.append(kwargs.get("weights_only"))
        return real(source, *args, **kwargs)

    monkeypatch.setattr(checkpoints.torch, "load", counting_load)
    return seen


def damages():
    """(name, damage(bytes) -> bytes): 6 single-bit flips at random offsets, 3 truncations."""
    draw = random.Random(9)
    flips = [(f"bit-flipped (bit {bit} of byte {offset})", lambda b, o=offset, m=1 << bit: flip(b, o, m))
             for offset, bit in ((draw.randrange(1, 10_000), draw.randrange(8)) for _ in range(6))]
    cuts = [("truncated (to half)", lambda b: b[: len(b) // 2]), ("truncated (by one byte)", lambda b: b[:-1]),
            ("truncated (to nothing)", lambda b: b"")]
    return flips + cuts


DAMAGES = damages()


@pytest.mark.parametrize("name, damage", DAMAGES, ids=[name for name, _ in DAMAGES])
def test_damaged_newest_is_caught_before_loading_and_the_previous_used(checkpointer, loads, caplog,
                                                                      name, damage, fault_table):
    newest = checkpoints_in(checkpointer.run_dir)[0]
    newest.write_bytes(damage(newest.read_bytes()))
    state = checkpointer.load()
    survived = state is not None and state["frames"] == 2048 and loads == [True]
    scenario = "bit-flipped checkpoint (fast)" if name.startswith("bit") else "truncated checkpoint (fast)"
    fault_table.record(scenario, 1, int(survived), "sha256 caught it before torch.load; previous used")
    assert state["frames"] == 2048 and torch.equal(state["weights"], state_at(2048)["weights"])
    assert loads == [True]  # the damaged file never reached torch.load; the good one, weights only
    assert f"checkpoint {newest} is corrupt: its sha256 differs" in caplog.text


def test_every_checkpoint_damaged_restarts_the_run_and_says_so(checkpointer, loads, caplog):
    for path in checkpoints_in(checkpointer.run_dir):
        path.write_bytes(flip(path.read_bytes(), 100, 1))
    assert checkpointer.load() is None
    assert loads == []
    assert "no valid checkpoint left; restarting the run from the beginning" in caplog.text


def test_a_pickled_object_is_refused_and_never_executed(checkpointer, tmp_path, caplog, fault_table):
    marker = tmp_path / "the-pickle-ran"
    plant_pickle(checkpointer.run_dir, 6144, marker)
    planted = checkpoint_path(checkpointer.run_dir, 6144)  # recorded, as a worker would: only those load
    checkpointer.registry.record_checkpoint(checkpointer.run_id, path=str(planted),
                                            sha256=recorded_digest(planted), frames=6144)
    state = checkpointer.load()
    fault_table.record("checkpoint holding a pickled object (fast)", 1,
                       int(state["frames"] == 4096 and not marker.exists()), "refused, never executed")
    assert state["frames"] == 4096
    assert not marker.exists()
    assert "cannot be loaded safely" in caplog.text
    with pytest.raises(CheckpointError, match="cannot be loaded safely"):
        read_checkpoint(checkpoint_path(checkpointer.run_dir, 6144))
    assert not marker.exists()


def test_the_planted_pickle_really_would_run_code(tmp_path):
    """The control: unpickled unsafely, the same payload does create its marker."""
    marker = tmp_path / "ran"
    pickle.loads(pickle.dumps(CreatesMarker(marker))).close()
    assert marker.exists()


def test_a_checkpoint_without_its_sha256_is_not_loaded(checkpointer, caplog):
    newest = checkpoints_in(checkpointer.run_dir)[0]
    digest_path(newest).unlink()
    assert checkpointer.load()["frames"] == 2048
    assert f"checkpoint {newest} has no sha256 beside it" in caplog.text


def test_checkpoints_rejected_on_load_do_not_crowd_out_new_ones(checkpointer):
    """Two corrupt checkpoints ahead of the restart point must go when a newer one is written;
    kept, they would make the newest valid one the third and prune it."""
    for path in checkpoints_in(checkpointer.run_dir):
        path.write_bytes(b"rot")
    assert checkpointer.load() is None
    checkpointer.save(state_at(1024), 1024)
    assert [p.name for p in checkpoints_in(checkpointer.run_dir)] == ["checkpoint-000000001024-a000000.pt"]
    assert checkpointer.load()["frames"] == 1024


def test_leftovers_of_dead_writes_are_removed(checkpointer):
    run_dir = checkpointer.run_dir
    temp = run_dir / ".checkpoint-000000006144.pt.tmp-99999"
    temp.write_bytes(b"half a checkpoint")
    orphan = digest_path(checkpoint_path(run_dir, 6144))
    orphan.write_text("0" * 64)
    assert checkpointer.load()["frames"] == 4096
    assert not temp.exists() and not orphan.exists()


def test_a_failed_write_keeps_the_previous_checkpoint(checkpointer, fault_table):
    big = {"frames": 6144, "weights": torch.zeros(1 << 20)}  # 4 MiB, over the 1 MiB limit below
    context = multiprocessing.get_context("spawn")
    with context.Pool(1) as pool:
        message = pool.apply(save_under_file_size_limit, (
            checkpointer.registry.url, checkpointer.run_id, str(checkpointer.run_dir), 1 << 20, 6144, big))
    files = sorted(p.name for p in checkpointer.run_dir.iterdir())
    kept = checkpointer.load()
    fault_table.record("checkpoint write fails (file size limit, fast)", 1,
                       int(kept["frames"] == 4096 and "File too large" in message), "previous kept")
    assert message.startswith(f"cannot write checkpoint {checkpoint_path(checkpointer.run_dir, 6144)}: File too large")
    assert "the run can resume from its checkpoint at 4096 frames" in message
    assert files == ["checkpoint-000000002048-a000000.pt", "checkpoint-000000002048-a000000.pt.sha256",
                     "checkpoint-000000004096-a000000.pt", "checkpoint-000000004096-a000000.pt.sha256",
                     "checkpoint-000000006144-a000000.pt.sha256"]  # no temp file; the digest is cleaned on load
    assert kept["frames"] == 4096
    assert not digest_path(checkpoint_path(checkpointer.run_dir, 6144)).exists()
    assert checkpointer.registry.get(checkpointer.run_id).checkpoint_frames == 4096
