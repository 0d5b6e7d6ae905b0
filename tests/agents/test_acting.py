"""A collection's acting pass once per seed and distinct input: the outputs of the full pass.

`igx.agents.acting.ActingTable` computes a feed-forward network's outputs on the inputs a seed
has not met yet in the collection and reads the rest from its table. Against the full stacked
pass on every row (`GroupAnswer.by_distinct_input` off), on real rollouts of a real Minigrid map
and a Section 4 graph: the same logits and values to rounding (the products run on other shapes),
at every step; and the network ran on each seed's distinct inputs only. That a seed's rounding does not depend on its group is
tests/agents/test_together.py's (bit for bit, with the table on).
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from igx.agents import acting
from igx.agents.config import resolve
from igx.agents.group import GroupAnswer, active_streams, collect_group
from igx.agents.trainer import Trainer

SMALL = {"num_envs": 8, "steps_per_env": 64}


def group_of(algo: str, env: str, family: str, seeds: int) -> list[Trainer]:
    config = resolve(algo, env, family, SMALL).config
    return [Trainer({**config, "seed": s}, s) for s in range(seeds)]


def rollouts(trainers: list[Trainer], distinct: bool, monkeypatch) -> list:
    monkeypatch.setattr(GroupAnswer, "by_distinct_input", distinct)
    return [mine for collected in collect_group(trainers, active_streams(trainers)) for mine in collected]


@pytest.mark.parametrize("algo, env, family", [("ppo", "late_explore", "minigrid"), ("elf", "late_explore", "minigrid"),
                                              ("advisor", "example_4", "graph")])
def test_every_step_reads_the_full_passs_outputs(algo, env, family, monkeypatch):
    """At every step of two collections (the second starting where the first left every env), the
    table's answer against the full stacked pass on the same rows: to rounding. (Whole rollouts
    are not compared: a rounding can flip a draw that falls on a CDF boundary, as one in some
    thousands of them does, and the trajectories part there.)"""
    trainers, checked = group_of(algo, env, family, 3), []
    tabled = GroupAnswer.all

    def checking(self, network, obs):
        logits, values = tabled(self, network, obs)
        full_logits, full_values = self.outputs(network, self.params(network), obs)
        torch.testing.assert_close(logits, full_logits, rtol=1e-5, atol=1e-6)
        torch.testing.assert_close(values, full_values, rtol=1e-5, atol=1e-6)
        checked.append(network)
        return logits, values

    monkeypatch.setattr(GroupAnswer, "all", checking)
    rollouts(trainers, True, monkeypatch)
    rollouts(trainers, True, monkeypatch)
    # a step asks for its stream's network, and for the peer's where the data policy reads one (ELF)
    per_collection = sum(SMALL["steps_per_env"] * (1 + (state.collector.policy.peer_network is not None)) + 1
                         for state in trainers[0].active_streams())
    assert len(checked) == 2 * per_collection


def test_the_network_runs_on_each_seeds_distinct_inputs_only(monkeypatch):
    trainers = group_of("ppo", "late_explore", "minigrid", 3)
    computed = []
    original = acting.stack_buckets

    def counting(inputs):
        computed.extend(len(mine) for mine in inputs)
        return original(inputs)

    monkeypatch.setattr(acting, "stack_buckets", counting)
    [rollout_0, rollout_1, rollout_2] = rollouts(trainers, True, monkeypatch)
    network = trainers[0].networks["policy"]
    distinct = sum(len(met_keys(network, rollout)) for rollout in (rollout_0, rollout_1, rollout_2))
    rows = 3 * (SMALL["steps_per_env"] + 1) * SMALL["num_envs"]
    assert sum(computed) == distinct < rows / 10  # each (seed, input) once, and far fewer than the rows


def test_a_seed_meets_its_inputs_in_its_own_table():
    """Two seeds showing the same input at one step read their own networks' outputs."""
    trainers = group_of("ppo", "late_explore", "minigrid", 2)
    answer = GroupAnswer(trainers)
    obs = {k: torch.from_numpy(np.stack([v, v])) for k, v in trainers[0].streams[0].collector.obs.items()}
    logits, values = answer.all("policy", obs)
    for seed, trainer in enumerate(trainers):
        own_logits, own_values = trainer.networks["policy"]({k: v[seed] for k, v in obs.items()})
        torch.testing.assert_close(logits[seed], own_logits, rtol=1e-5, atol=1e-6)
        torch.testing.assert_close(values[seed], own_values, rtol=1e-5, atol=1e-6)
    assert not torch.allclose(logits[0], logits[1])  # the two seeds' networks differ
    again_logits, again_values = answer.all("policy", obs)  # all read from the tables now
    assert torch.equal(again_logits, logits) and torch.equal(again_values, values)


def met_keys(network, rollout) -> np.ndarray:
    """The distinct input keys of a rollout's steps, its bootstrap observation included: what the
    collection's table was asked for."""
    steps = {k: torch.cat([v, rollout.last_obs[k].unsqueeze(0)]) for k, v in rollout.obs.items()}
    return np.unique(network.input_keys({k: v.reshape(-1, *v.shape[2:]).numpy() for k, v in steps.items()}))


def test_a_table_starts_with_what_its_seed_met_in_the_last_update(monkeypatch):
    """After a collection each trainer holds the distinct inputs its seed met (and its checkpoint
    keeps them); the next update's table computes them in one pass up front, and afterwards the
    network runs only on inputs the seed had not met in either collection."""
    trainers = group_of("ppo", "late_explore", "minigrid", 3)
    network = trainers[0].networks["policy"]
    first = rollouts(trainers, True, monkeypatch)
    for trainer, rollout in zip(trainers, first):
        held = trainer.acting_inputs["policy"]
        assert np.array_equal(network.input_keys({k: v.numpy() for k, v in held.items()}), met_keys(network, rollout))
        restored = Trainer(trainer.config, trainer.seed)
        restored.load_state_dict(trainer.state_dict())
        assert all(torch.equal(restored.acting_inputs["policy"][k], v) for k, v in held.items())
    passes = []
    original = acting.stack_buckets

    def counting(inputs):
        passes.append([len(mine) for mine in inputs])
        return original(inputs)

    monkeypatch.setattr(acting, "stack_buckets", counting)
    second = rollouts(trainers, True, monkeypatch)
    prefilled, *during = passes
    assert prefilled == [len(met_keys(network, rollout)) for rollout in first]
    for seed, (before, after) in enumerate(zip(first, second)):
        new = np.setdiff1d(met_keys(network, after), met_keys(network, before))
        assert sum(counts[seed] for counts in during) == len(new)
