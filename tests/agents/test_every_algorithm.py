"""Every algorithm of the table: resume is exact mid-run (ELF's horizon and switching times,
Teacher Distill then PPO's phase included), metrics are finite, the deployed network is evaluated."""

import io
import math

import pytest
import torch

from igx.agents import spec
from igx.agents.config import resolve
from igx.agents.group import update_group
from igx.agents.trainer import Trainer

ENVS = [("late_explore", "minigrid"), ("example_4", "graph")]
OVERRIDES = {"frames": 2048, "eval_every": 512, "eval_episodes": 24, "num_envs": 4, "steps_per_env": 64,
             "minibatch_size": 64}  # 8 updates of 256 frames (ELF: 4 of 512)


def through_checkpoint(state: dict) -> dict:
    buffer = io.BytesIO()
    torch.save(state, buffer)
    return torch.load(io.BytesIO(buffer.getvalue()), weights_only=True)


def train(trainer: Trainer, until: int) -> list:
    evaluations = []
    while trainer.frames < until:
        metrics = update_group([trainer])[0]
        assert metrics and all(math.isfinite(v) for v in metrics.values()), metrics
        if trainer.frames % int(trainer.config["eval_every"]) == 0:
            evaluations.append(trainer.evaluate())
    return evaluations


@pytest.mark.parametrize("env, family", ENVS)
@pytest.mark.parametrize("algo", spec.algorithm_ids())
def test_resume_mid_run_is_exact(algo, env, family):
    config = {**resolve(algo, env, family, OVERRIDES).config, "seed": 5}
    total = int(config["frames"])
    straight = Trainer(config, 5)
    expected = train(straight, total)
    interrupted = Trainer(config, 5)
    first = train(interrupted, total // 4 + 1)  # stop inside the first quarter (Teacher Distill's phase 1)
    resumed = Trainer(config, 5)
    resumed.load_state_dict(through_checkpoint(interrupted.state_dict()))
    assert first + train(resumed, total) == expected
    for name, net in straight.networks.items():
        for key, tensor in net.state_dict().items():
            assert torch.equal(tensor, resumed.networks[name].state_dict()[key]), f"{algo} {name}.{key}"


def test_elf_switching_horizon_adapts_and_survives_resume():
    config = {**resolve("elf", "late_explore", "minigrid", {**OVERRIDES, "frames": 4096}).config, "seed": 1}
    trainer = Trainer(config, 1)
    follower = trainer.streams[0].collector.policy
    assert follower.horizon == 162  # max_steps until an explorer episode has finished
    train(trainer, 4096)
    assert len(follower.recent_lengths) == 16 and follower.horizon < 162
    restored = Trainer(config, 1)
    restored.load_state_dict(through_checkpoint(trainer.state_dict()))
    again = restored.streams[0].collector.policy
    assert again.horizon == follower.horizon and torch.equal(again.switch_at, follower.switch_at)


def test_teacher_distill_then_ppo_switches_phase_by_frames():
    config = {**resolve("teacher_distill_ppo", "example_2", "graph", OVERRIDES).config, "seed": 0}
    trainer = Trainer(config, 0)
    phases = []
    while trainer.frames < config["frames"]:
        phases.append([s.stream.name for s in trainer.active_streams()])
        update_group([trainer])[0]
    assert phases == [["distill"]] * 2 + [["refine"]] * 6  # 25% of 8 updates


def test_deployed_networks():
    assert Trainer({**resolve("elf", "example_1", "graph", OVERRIDES).config, "seed": 0}, 0).deployed is not None
    elf = Trainer({**resolve("elf", "example_1", "graph", OVERRIDES).config, "seed": 0}, 0)
    assert elf.deployed is elf.networks["explorer"]
    advisor = Trainer({**resolve("advisor", "late_explore", "minigrid", {}).config, "seed": 0}, 0)
    assert sum(p.numel() for p in advisor.deployed.parameters()) == 304_511  # the original's count
