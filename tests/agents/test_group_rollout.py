"""The (S, N) group collection against the per-seed reference collection it replaces.

`Collector.collection` (a coroutine per seed, what recurrent networks still use) is the reference:
driven alone, with its forwards answered by the same stack-of-one pass, it must give exactly the
rollout `collect_stacked` gives, field by field, and leave the collector, its data policy and its
env in exactly the same state, for every data policy (learner, expert, ELF's switch) and with
episodes truncated at the time limit inside the rollout.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from environments.minigrid.expert import DONE, TOGGLE
from igx.agents.config import resolve
from igx.agents.group import GroupAnswer, GroupEnvs, collect_stacked, drive_collections
from igx.agents.trainer import Trainer

# single_branch ends episodes at 98 steps, so 128 steps a rollout cross the time limit
SMALL = {"num_envs": 6, "steps_per_env": 128, "eval_episodes": 8}


def never_ending(trainer: Trainer) -> None:
    """Networks that never pick the actions that end an episode: every episode runs to the limit."""
    with torch.no_grad():
        for network in trainer.networks.values():
            network.policy_head[-1].bias[[TOGGLE, DONE]] = -1e4


def trainers_of(algo: str, seed: int, truncating: bool) -> Trainer:
    trainer = Trainer(resolve(algo, "single_branch", "minigrid", SMALL).config, seed)
    if truncating:
        never_ending(trainer)
    return trainer


class StackOfOne:
    """Answers coroutine requests with the stack-of-one pass `collect_stacked` uses for S = 1."""

    def __init__(self, trainer: Trainer):
        self.answer = GroupAnswer([trainer])

    def __call__(self, requests: dict) -> dict:
        return {i: (*self.answer.one(0, r.network, r.obs), None, None) for i, r in requests.items()}


def reference(trainer: Trainer, state) -> object:
    collection = state.collector.collection(state.stream.network, trainer.generator)
    return drive_collections([collection], StackOfOne(trainer), GroupEnvs([state.collector.env]))[0]


def grouped(trainer: Trainer, state) -> object:
    envs = GroupEnvs([state.collector.env])
    return collect_stacked([state.collector], state.stream.network, [trainer.generator], GroupAnswer([trainer]),
                         envs.step_stacked)[0]


def assert_equal(a, b, where: str) -> None:
    if isinstance(a, torch.Tensor):
        assert torch.equal(a, b), where
    elif isinstance(a, np.ndarray):
        assert np.array_equal(a, b), where
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for key in a:
            assert_equal(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            assert_equal(x, y, f"{where}[{i}]")
    else:
        assert a == b, where


@pytest.mark.parametrize("algo, truncating", [("ppo", False), ("ppo", True), ("teacher_distill", False),
                                              ("elf", True), ("elf", False)])
def test_group_collection_is_the_per_seed_collection(algo, truncating):
    mine, theirs = trainers_of(algo, 3, truncating), trainers_of(algo, 3, truncating)
    truncated = 0
    for _ in range(2):  # two rollouts: the second starts from the state the first left
        for state_a, state_b in zip(mine.active_streams(), theirs.active_streams()):
            a, b = reference(mine, state_a), grouped(theirs, state_b)
            for field in dataclasses.fields(a):
                assert_equal(getattr(a, field.name), getattr(b, field.name), field.name)
            assert_equal(state_a.collector.state_dict(), state_b.collector.state_dict(), "collector")
            truncated += len(a.truncations)
        assert torch.equal(torch.rand(3, generator=mine.generator), torch.rand(3, generator=theirs.generator))
    assert (truncated > 0) == truncating


def test_joined_env_sets_step_as_the_sets_do_one_by_one():
    """Three seeds' env sets stepped as one joined set answer what each set answers alone."""
    joined = [trainers_of("ppo", s, True).streams[0].collector for s in range(3)]
    alone = [trainers_of("ppo", s, True).streams[0].collector for s in range(3)]
    envs = GroupEnvs([c.env for c in joined])
    actions = np.random.default_rng(0).integers(0, 5, size=(100, 3, SMALL["num_envs"]))
    for row in actions:
        together = envs.step_stacked(row)
        for seed, collector in enumerate(alone):
            obs, reward, terminated, truncated, info = collector.env.step(row[seed])
            assert_equal({k: v[seed] for k, v in together[0].items()}, obs, "obs")
            assert_equal(together[1][seed], reward, "reward")
            assert_equal(together[2][seed], terminated, "terminated")
            assert_equal(together[3][seed], truncated, "truncated")
            assert_equal({k: v[seed] for k, v in together[4]["final_obs"].items()}, info["final_obs"], "final_obs")
    envs.release()
    for a, b in zip(joined, alone):
        assert_equal(a.env.state_dict(), b.env.state_dict(), "env state")
