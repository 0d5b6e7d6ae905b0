"""The evaluation schedule (docs/decisions.md "Evaluation schedule"): frame 0 once, every multiple of eval_every, and the last
frame, each at most once; the same frames in the registry, in `evaluation_frames` and in igx
bench's projection; resume stays exact around the frame-0 evaluation."""

from __future__ import annotations

import io

import pytest
import torch

from clitools import igx, igx_json
from exact_resume import (assert_same_weights, declare_lost_and_requeue, enqueue, evaluation_rows, final_weights,
                          start_worker, train_uninterrupted)
from igx.agents.config import resolve
from igx.agents.loop import GONE, TrainingRun, evaluation_due, evaluation_frames, train_group
from igx.agents.trainer import Trainer
from igx.bench.projection import evaluations_per_run, figure2_config
from igx.cli.run import execute
from igx.runs.checkpoints import checkpoints_in
from igx.runs.records import ClaimLost, NewRun
from igx.runs.registry import Registry

EPISODES = ("--set", "eval_episodes=16", "--jobs", "1")
SMALL = {"eval_episodes": 16, "num_envs": 4, "steps_per_env": 64, "minibatch_size": 64}  # 256 frames an update


def frames_of(rows) -> list[int]:
    return [row.frames for row in rows]


# -- the schedule, through the CLI and real workers ------------------------------------------------
@pytest.mark.parametrize("flags, expected", [
    (("--frames", "12288", "--eval-every", "8192"), [0, 8192, 12288]),  # the last frame, no multiple
    (("--frames", "4096"), [0, 4096]),  # shorter than eval_every (8192): used to record nothing at all
])
def test_igx_run_evaluates_frame_0_the_multiples_and_the_last_frame(igx_home, flags, expected):
    result = igx("run", "--algo", "ppo", "--env", "example_1", *flags, *EPISODES)
    assert result.exit_code == 0, result.output
    run = igx_json("ls", "--json")[0]
    shown = igx_json("show", run["id"], "--json")
    assert [e["frames"] for e in shown["evaluations"]] == expected
    # the projection of igx bench counts what the loop really did
    assert evaluations_per_run(shown["config"]) == len(shown["evaluations"])


def test_every_schedule_in_the_registry_is_the_one_evaluation_frames_gives(igx_home):
    cases = [  # (algo, overrides, frames expected); one worker trains them one after another
        ("ppo", {"frames": 8192, "eval_every": 4096}, [0, 4096, 8192]),  # a multiple: no second last point
        ("ppo", {"frames": 6144, "eval_every": 2048}, [0, 2048, 4096, 6144]),
        ("elf", {"frames": 12288, "eval_every": 8192}, [0, 8192, 12288]),  # 4096 frames an update
        ("teacher_distill_ppo", {"frames": 4096, "eval_every": 4096}, [0, 4096]),
    ]
    igx_home.mkdir(parents=True)
    registry = Registry()
    resolved = [resolve(algo, "example_1", "graph", {**overrides, "eval_episodes": 16}) for algo, overrides, _ in cases]
    configs = [r.config for r in resolved]
    runs = registry.add_runs([NewRun(group=r.group, algo=r.config["algo"], env=r.config["env"], seed=0,
                                     frames_total=int(r.config["frames"]), config={**r.config, "seed": 0})
                              for r in resolved])
    assert execute(registry, [r.id for r in runs], jobs=1, batch_seeds=1, threads=1) == 0
    for run, config, (algo, _, expected) in zip(runs, configs, cases):
        recorded = frames_of(registry.evaluations(run.id))
        assert recorded == expected == evaluation_frames(config), algo
        assert evaluations_per_run(config) == len(recorded)


def test_the_projection_counts_frame_0_and_the_last_frame_of_a_figure2_run():
    # 2^20 frames, every 8192: 128 multiples and frame 0 (the last frame is the 128th multiple)
    assert evaluations_per_run(figure2_config("ppo")) == 129
    assert evaluations_per_run(figure2_config("elf")) == 129  # 4096 frames an update: the same points
    assert evaluation_frames(figure2_config("ppo"))[:3] == [0, 8192, 16384]


def test_each_update_evaluates_at_most_once_and_frame_0_only_before_the_first():
    config = {"eval_every": 4096, "frames": 8192}
    assert evaluation_due(0, 0, config)
    assert not evaluation_due(2048, 2048, config)  # resumed at 2048: no second frame-0 point
    assert [evaluation_due(f - 2048, f, config) for f in (2048, 4096, 6144, 8192)] == [False, True, False, True]
    assert evaluation_due(8192, 10240, {"eval_every": 4096, "frames": 9000})  # passes the budget: the last point


# -- the schedule through the training loop ----------------------------------------------------------
class ListSink:
    """Evaluations in memory; `kill_at_metrics` raises Killed on that metrics call (a SIGKILL
    before the update's checkpoint); `lost` makes every evaluation find its claim gone."""

    def __init__(self, kill_at_metrics: int | None = None, lost: bool = False):
        self.rows, self.calls, self.kill_at, self.lost = [], 0, kill_at_metrics, lost

    def metrics(self, frames, values):
        self.calls += 1
        if self.calls == self.kill_at:
            raise Killed

    def evaluation(self, result):
        if self.lost:
            raise ClaimLost("s1", "add evaluations")
        self.rows.append(result)

    def flush(self):
        pass


class Killed(Exception):
    pass


class MemoryCheckpointer:
    """The latest state, serialised as a real checkpoint is."""

    def __init__(self, saved: bytes | None = None):
        self.saved, self.frames = saved, None

    def load(self, apply):
        if self.saved:
            apply(torch.load(io.BytesIO(self.saved), weights_only=True))
        return bool(self.saved)

    def save(self, state, frames):
        buffer = io.BytesIO()
        torch.save(state, buffer)
        self.saved, self.frames = buffer.getvalue(), frames


def graph_config(**overrides) -> dict:
    return {**resolve("ppo", "example_1", "graph", {**SMALL, **overrides}).config, "seed": 0}


def member(config: dict, sink=None, saved: bytes | None = None, key: str = "s0") -> TrainingRun:
    seed = int(config["seed"])
    return TrainingRun(Trainer(config, seed), sink or ListSink(), MemoryCheckpointer(saved), key)


def stop_after(calls: int):
    count = iter(range(calls + 1))
    return lambda: next(count, calls) >= calls


def straight_rows(config: dict) -> list:
    alone = member(config)
    assert train_group([alone], lambda: False) == {"s0": "finished"}
    return alone.sink.rows


def test_a_budget_between_updates_ends_with_an_evaluation_at_the_real_frame_count():
    config = graph_config(eval_every=1024)
    config["frames"] = 3000  # not whole updates of 256 (the CLI rounds; a stored config need not be)
    rows = straight_rows(config)
    assert frames_of(rows) == [0, 1024, 2048, 3072] == evaluation_frames(config)


def test_a_stop_before_the_first_update_resumes_to_the_same_evaluations():
    config = graph_config(frames=1024, eval_every=512)
    expected = straight_rows(config)
    stopped = member(config)
    assert train_group([stopped], stop_after(0)) == {"s0": "interrupted"}
    assert stopped.sink.rows == [] and stopped.checkpointer.frames == 0
    resumed = member(config, saved=stopped.checkpointer.saved)
    train_group([resumed], lambda: False)
    assert resumed.sink.rows == expected and frames_of(expected) == [0, 512, 1024]


def test_a_stop_after_the_frame_0_evaluation_resumes_without_evaluating_0_again():
    config = graph_config(frames=1024, eval_every=512)
    expected = straight_rows(config)
    stopped = member(config)
    train_group([stopped], stop_after(1))  # one update: 256 frames, between frame 0 and 512
    assert frames_of(stopped.sink.rows) == [0] and stopped.checkpointer.frames == 256
    resumed = member(config, saved=stopped.checkpointer.saved)  # its evaluation generator has moved on
    train_group([resumed], lambda: False)
    assert stopped.sink.rows + resumed.sink.rows == expected


def test_a_kill_between_the_frame_0_evaluation_and_the_first_checkpoint_resumes_exactly():
    config = graph_config(frames=1024, eval_every=512)
    expected = straight_rows(config)
    killed = member(config, ListSink(kill_at_metrics=2))  # dies after update 2, long before update 10
    with pytest.raises(Killed):
        train_group([killed], lambda: False)
    assert frames_of(killed.sink.rows) == [0] and killed.checkpointer.saved is None
    again = member(config)  # nothing saved: from scratch, frame 0 evaluated again
    train_group([again], lambda: False)
    assert again.sink.rows == expected and again.sink.rows[0] == killed.sink.rows[0]


def test_a_member_whose_claim_is_gone_at_its_frame_0_evaluation_leaves_before_training():
    config = graph_config(frames=512, eval_every=512)
    lost = member({**config, "seed": 1}, ListSink(lost=True), key="s1")
    mate = member(config)
    assert train_group([lost, mate], lambda: False) == {"s1": GONE, "s0": "finished"}
    assert lost.trainer.frames == 0 and lost.checkpointer.saved is None
    assert mate.sink.rows == straight_rows(config)


def test_vizdoom_follows_the_same_schedule():
    tiny = {"frames": 192, "eval_every": 128, "eval_episodes": 2, "eval_pool": 2, "num_envs": 2, "steps_per_env": 32,
            "recurrence": 8, "minibatch_size": 16, "epochs": 1}  # 64 frames an update
    config = {**resolve("ppo", "monster_room_1", "vizdoom", tiny).config, "seed": 0}
    doom = member(config)
    try:
        assert train_group([doom], lambda: False) == {"s0": "finished"}
    finally:
        doom.trainer.close()
    assert frames_of(doom.sink.rows) == [0, 128, 192] == evaluation_frames(config)


# -- a real worker SIGKILLed between the frame-0 evaluation and the next -----------------------------
@pytest.mark.slow  # a real worker killed and resumed beside its twin: ~15 s idle, the fault suite's kind
@pytest.mark.faults
def test_a_worker_killed_after_the_frame_0_evaluation_resumes_to_its_twins_rows(tmp_path, monkeypatch):
    overrides = {"frames": 8192, "eval_every": 4096, "eval_episodes": 16}  # 4 updates: one checkpoint, at the end
    monkeypatch.setenv("IGX_HOME", str(tmp_path))  # enqueue sets IGX_HOME; monkeypatch puts it back
    twin_home, home = tmp_path / "twin", tmp_path / "killed"
    twin, twin_id = enqueue(twin_home, "ppo", "example_1", "graph", 2, overrides)
    train_uninterrupted(twin_home, twin_id)
    registry, run_id = enqueue(home, "ppo", "example_1", "graph", 2, overrides)
    monkeypatch.setenv("IGX_FAULT", "evaluation_transaction:2")  # SIGKILL inside the 4096 evaluation's write
    killed = start_worker(home, run_id)
    monkeypatch.delenv("IGX_FAULT")
    assert killed.wait(timeout=300) == -9
    assert frames_of(registry.evaluations(run_id)) == [0]
    assert checkpoints_in(home / "runs" / run_id) == []  # nothing to resume from: frame 0 comes again
    declare_lost_and_requeue(registry, run_id)
    train_uninterrupted(home, run_id)
    rows = evaluation_rows(registry, run_id)
    assert [r["frames"] for r in rows] == [0, 4096, 8192]
    assert rows == evaluation_rows(twin, twin_id) and registry.metrics(run_id) == twin.metrics(twin_id)
    assert_same_weights(final_weights(home / "runs" / run_id), final_weights(twin_home / "runs" / twin_id))
