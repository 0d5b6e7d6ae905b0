"""Checkpoint files per claim and per format (fast, no training): tiny state dicts, a real registry.

A stale worker (an earlier attempt whose claim is gone) never prunes a later attempt's files;
loading takes only what the registry recorded; a checkpoint of another format version, or whose
state the trainer rejects, falls back to an older one, or stops the resume with one line.
"""

from __future__ import annotations

import logging

import pytest
import torch

from igx.runs.checkpoints import (CHECKPOINT_FORMAT, FORMAT_KEY, CheckpointError, RegistryCheckpointer,
                                  checkpoint_path, checkpoints_in, digest_path, frames_of, read_checkpoint,
                                  recorded_digest, serialise, sha256_of, write_atomically)
from igx.runs.claims import ClaimedRegistry
from igx.runs.records import ClaimLost, NewRun, WorkerIdentity
from igx.runs.registry import Registry

LOGGER = "igx.test.checkpoint_files"


def state_at(frames: int) -> dict:
    return {"frames": frames, "weights": torch.arange(8, dtype=torch.float32) + frames}


@pytest.fixture
def registry(tmp_path):
    with Registry(f"sqlite:///{tmp_path / 'registry.db'}") as opened:
        yield opened


@pytest.fixture
def run_id(registry):
    (run,) = registry.add_runs([NewRun("g", "ppo", "late_explore", 0, 65536, {})])
    return run.id


@pytest.fixture
def run_dir(tmp_path, run_id):
    return tmp_path / "runs" / run_id


@pytest.fixture
def caplog_warnings(caplog):
    caplog.set_level(logging.INFO, logger=LOGGER)
    return caplog


def checkpointer(registry, run_id, run_dir, attempt=0) -> RegistryCheckpointer:
    return RegistryCheckpointer(registry, run_id, run_dir, logging.getLogger(LOGGER), attempt)


def plant(registry, run_id, run_dir, state: dict, frames: int, *, record: bool = True):
    """A checkpoint file exactly as it would be written, holding `state` as it is (no format
    key added), recorded in the registry unless `record` is False."""
    payload = serialise(state)
    path = checkpoint_path(run_dir, frames)
    write_atomically(digest_path(path), sha256_of(payload).encode())
    write_atomically(path, payload)
    if record:
        registry.record_checkpoint(run_id, path=str(path), sha256=sha256_of(payload), frames=frames)
    return path


def loaded_frames(saver: RegistryCheckpointer, apply=None) -> list[int]:
    applied: list[int] = []
    saver.load(apply or (lambda state: applied.append(state["frames"])))
    return applied


def names(run_dir) -> set[str]:
    return {path.name for path in run_dir.iterdir()}


# -- per-claim files -------------------------------------------------------------------------

def test_a_file_name_carries_its_attempt_and_old_names_read_as_attempt_0(registry, run_id, run_dir):
    checkpointer(registry, run_id, run_dir, attempt=3).save(state_at(4096), 4096)
    old = plant(registry, run_id, run_dir, {"frames": 2048}, 2048, record=False)
    old.rename(run_dir / "checkpoint-000000002048.pt")
    digest_path(old).rename(run_dir / "checkpoint-000000002048.pt.sha256")
    found = checkpoints_in(run_dir)
    assert [p.name for p in found] == ["checkpoint-000000004096-a000003.pt", "checkpoint-000000002048.pt"]
    assert [frames_of(p) for p in found] == [4096, 2048]
    assert read_checkpoint(found[1], recorded_digest(found[1]))["frames"] == 2048
    assert read_checkpoint(found[0], recorded_digest(found[0]))[FORMAT_KEY] == CHECKPOINT_FORMAT


def test_a_stale_attempt_saving_and_pruning_leaves_a_later_attempts_files_alone(registry, run_id, run_dir):
    newer = checkpointer(registry, run_id, run_dir, attempt=2)
    for frames in (20480, 40960, 61440):
        newer.save(state_at(frames), frames)
    # attempt 2 mid-write: its digest is in place, its checkpoint still a temp file
    in_progress = checkpoint_path(run_dir, 81920, attempt=2)
    write_atomically(digest_path(in_progress), b"0" * 64, tag="a2-")
    (run_dir / f".{in_progress.name}.tmp-a2-4242").write_bytes(b"half a checkpoint")
    before = names(run_dir)
    assert len(checkpoints_in(run_dir)) == 2 and len(before) == 6
    stale = checkpointer(registry, run_id, run_dir, attempt=1)
    stale.save(state_at(10240), 10240)  # behind attempt 2: today's rule would prune all of 2's files
    stale.prune(10240)
    after = names(run_dir)
    assert before <= after, f"attempt 2 lost {sorted(before - after)}"
    assert after - before == {"checkpoint-000000010240-a000001.pt", "checkpoint-000000010240-a000001.pt.sha256"}


def test_a_stale_attempt_whose_claim_is_gone_prunes_nothing(registry, run_id, run_dir):
    worker = WorkerIdentity.current()
    (first,) = registry.claim(worker, run_ids=[run_id])
    stale = checkpointer(ClaimedRegistry(registry, [first]), run_id, run_dir, attempt=first.attempts)
    for frames in (20480, 40960, 61440):
        stale.save(state_at(frames), frames)
    registry.set_status(run_id, "interrupted")
    registry.requeue([run_id])
    (second,) = registry.claim(worker, run_ids=[run_id])
    assert second.attempts == first.attempts + 1
    checkpointer(ClaimedRegistry(registry, [second]), run_id, run_dir, attempt=second.attempts).load(lambda s: None)
    before = names(run_dir)
    with pytest.raises(ClaimLost):
        stale.save(state_at(81920), 81920)
    assert names(run_dir) - before == {f"checkpoint-000000081920-a{first.attempts:06d}.pt",
                                       f"checkpoint-000000081920-a{first.attempts:06d}.pt.sha256"}
    assert before <= names(run_dir)  # nothing pruned: the files are the new claim's business now
    assert registry.get(run_id).checkpoint_frames == 61440


def test_pruning_removes_earlier_attempts_files_by_the_keep_newest_two_rule(registry, run_id, run_dir):
    first = checkpointer(registry, run_id, run_dir, attempt=1)
    for frames in (20480, 40960, 61440):
        first.save(state_at(frames), frames)
    second = checkpointer(registry, run_id, run_dir, attempt=2)
    second.save(state_at(61440), 61440)  # the same state again: attempt 1's copy goes
    second.save(state_at(81920), 81920)
    assert [p.name for p in checkpoints_in(run_dir)] == ["checkpoint-000000081920-a000002.pt",
                                                         "checkpoint-000000061440-a000002.pt"]


# -- what loading considers ------------------------------------------------------------------

def test_a_file_above_the_recorded_frames_is_not_loaded(registry, run_id, run_dir, caplog_warnings):
    saver = checkpointer(registry, run_id, run_dir)
    saver.save(state_at(2048), 2048)
    saver.save(state_at(4096), 4096)
    unrecorded = plant(registry, run_id, run_dir, {**state_at(6144), FORMAT_KEY: 1}, 6144, record=False)
    assert loaded_frames(saver) == [4096]
    noted = f"checkpoint {unrecorded} is not recorded in the registry (which has 4096): not loaded"
    assert noted in caplog_warnings.text
    assert saver.load()["frames"] == 4096  # the no-argument form still hands back the state itself


def test_nothing_recorded_means_nothing_to_load(registry, run_id, run_dir):
    plant(registry, run_id, run_dir, state_at(2048), 2048, record=False)
    assert checkpointer(registry, run_id, run_dir).load(lambda state: pytest.fail("applied")) is False


# -- format versions and states that do not fit ----------------------------------------------

def test_a_format_2_checkpoint_falls_back_to_the_format_1_one_with_a_warning(registry, run_id, run_dir,
                                                                            caplog_warnings):
    saver = checkpointer(registry, run_id, run_dir)
    saver.save(state_at(2048), 2048)
    newer = plant(registry, run_id, run_dir, {**state_at(4096), FORMAT_KEY: 2}, 4096)
    assert loaded_frames(saver) == [2048]
    assert (f"checkpoint {newer} has format version 2; this igx reads 1; trying an earlier checkpoint"
            in caplog_warnings.text)


def test_a_file_without_a_format_key_is_format_1(registry, run_id, run_dir):
    plant(registry, run_id, run_dir, state_at(2048), 2048)
    applied: list[dict] = []
    assert checkpointer(registry, run_id, run_dir).load(applied.append) is True
    assert applied[0].keys() == {"frames", "weights"}  # the format key is not handed to the trainer


def test_only_format_2_checkpoints_stop_the_resume_with_one_line(registry, run_id, run_dir):
    plant(registry, run_id, run_dir, {**state_at(2048), FORMAT_KEY: 2}, 2048)
    newest = plant(registry, run_id, run_dir, {**state_at(4096), FORMAT_KEY: 2}, 4096)
    with pytest.raises(CheckpointError) as raised:
        checkpointer(registry, run_id, run_dir).load(lambda state: pytest.fail("applied"))
    message = str(raised.value)
    assert "\n" not in message
    assert message.startswith(f"checkpoint {newest} has format version 2; this igx reads 1: resume with"
                              " the igx version that wrote it, or delete the run's checkpoints")
    assert str(run_dir) in message and message.endswith("to retrain from the start")


def test_a_state_the_trainer_rejects_falls_back_to_an_older_one(registry, run_id, run_dir, caplog_warnings):
    saver = checkpointer(registry, run_id, run_dir)
    saver.save({**state_at(2048), "optimizers": {}}, 2048)
    saver.save(state_at(4096), 4096)  # a layout change lost the key
    applied: list[int] = []

    def apply(state: dict) -> None:
        state["optimizers"]
        applied.append(state["frames"])

    assert saver.load(apply) is True and applied == [2048]
    warned = "does not fit this igx's trainer (KeyError: 'optimizers'); trying an earlier checkpoint"
    assert warned in caplog_warnings.text


def test_states_that_never_fit_stop_the_resume_instead_of_restarting(registry, run_id, run_dir):
    saver = checkpointer(registry, run_id, run_dir)
    saver.save(state_at(2048), 2048)
    saver.save(state_at(4096), 4096)

    def apply(state: dict) -> None:
        raise RuntimeError("size mismatch for weights\nsecond line")

    with pytest.raises(CheckpointError, match=r"\(format version 1\) does not fit this igx's trainer "
                                              r"\(RuntimeError: size mismatch for weights\): resume with") as raised:
        saver.load(apply)
    assert "\n" not in str(raised.value)


def test_corrupt_checkpoints_still_restart_from_the_beginning(registry, run_id, run_dir, caplog_warnings):
    saver = checkpointer(registry, run_id, run_dir)
    saver.save(state_at(2048), 2048)
    saver.save(state_at(4096), 4096)
    for path in checkpoints_in(run_dir):
        path.write_bytes(b"rot")
    assert saver.load(lambda state: pytest.fail("applied")) is False
    assert "no valid checkpoint left; restarting the run from the beginning" in caplog_warnings.text
