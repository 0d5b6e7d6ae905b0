"""Every collection against a plain loop written out here, step by step, for one env set.

The reference (`plain_rollout`) steps one seed's env set with its networks and data policy in the
most direct way, keeping its own records, episode sums and truncated episodes' final
observations; it shares no code with the collection it checks. The group's (S, N) collection
(`collect_stacked`, feed-forward networks) and the per-seed coroutine (`Collector.collection`,
recurrent networks) must give exactly its rollout, field by field, dtype and bit, and leave the
collector, its data policy, its env and the seed's generator in exactly the state it leaves, for
every data policy (learner, expert, ELF's switch) and with episodes truncated at the time limit
inside the rollout. The stacked pass runs on every row here (`GroupAnswer.by_distinct_input`
off): what is checked is the loop's bookkeeping against outputs computed the plain loop's way;
the acting table that computes them once per distinct input is tests/agents/test_acting.py's.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from environments.minigrid.expert import DONE, TOGGLE
from environments.vizdoom.game import TURN_LEFT
from igx.agents.config import resolve
from igx.agents.group import GroupAnswer, GroupEnvs, collect_stacked, drive_collections
from igx.agents.rollout import Rollout
from igx.agents.trainer import Trainer

@pytest.fixture(autouse=True)
def every_row(monkeypatch):
    """The stacked pass on every row of every step, as the plain loop's `stack_of_one` computes it."""
    monkeypatch.setattr(GroupAnswer, "by_distinct_input", False)


# single_branch ends episodes at 98 steps, so 128 steps a rollout cross the time limit
SMALL = {"num_envs": 6, "steps_per_env": 128, "eval_episodes": 8}
# Monster Room 1 cuts episodes at 72 steps, so two rollouts of 40 steps cross the time limit
VIZDOOM = {"num_envs": 2, "steps_per_env": 40, "eval_episodes": 2, "eval_pool": 2, "recurrence": 8,
           "minibatch_size": 16}


def never_ending(trainer: Trainer) -> None:
    """Networks that never pick the actions that end an episode: every episode runs to the limit."""
    with torch.no_grad():
        for network in trainer.networks.values():
            network.policy_head[-1].bias[[TOGGLE, DONE]] = -1e4


def turning_in_place(trainer: Trainer) -> None:
    """ViZDoom networks that only turn left: no early stop fires, every episode runs to the limit."""
    with torch.no_grad():
        for network in trainer.networks.values():
            network.policy_head[-1].bias[TURN_LEFT] = 1e4


def trainers_of(algo: str, seed: int, truncating: bool) -> Trainer:
    trainer = Trainer(resolve(algo, "single_branch", "minigrid", SMALL).config, seed)
    if truncating:
        never_ending(trainer)
    return trainer


def tensors(obs: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
    return {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in obs.items()}


def log_prob_of(log_probs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    return log_probs.gather(1, actions.unsqueeze(1)).squeeze(1)


@torch.no_grad()
def plain_rollout(collector, network: str, outputs, generator: torch.Generator) -> dict:
    """The rollout of one env set as a plain loop: every Rollout field, and the collector left as
    the loop leaves it. `outputs(network, obs, memory)` -> (logits, values, memory after or None)."""
    env, policy, peer = collector.env, collector.policy, collector.policy.peer_network
    obs, memory, starts, first_memory = collector.obs, collector.memory, collector.starts, collector.memory
    returns, lengths = collector.running_return.copy(), collector.running_length.copy()
    steps, truncations, finished = [], [], {"episode_returns": [], "episode_lengths": [], "episode_successes": []}
    for t in range(collector.steps):
        obs_t = tensors(obs)
        logits, values, memory_after = outputs(network, obs_t, memory)
        peer_logits = outputs(peer, obs_t, memory)[0] if peer is not None else None
        actions, controlled = policy.act(obs_t, logits, generator, peer_logits)
        obs, reward, terminated, truncated, info = env.step(actions.numpy())
        done = terminated | truncated
        next_memory = None if memory_after is None else memory_after * torch.from_numpy(~done).float().unsqueeze(1)
        next_values = outputs(network, tensors(obs), next_memory)[1].clone()
        if truncated.any():  # the cut episodes' final observations, valued together in one pass
            envs = torch.from_numpy(np.flatnonzero(truncated))
            final = tensors({k: v[truncated] for k, v in info["final_obs"].items()})
            next_values[envs] = outputs(network, final, None if memory_after is None else memory_after[envs])[1]
            truncations.append((t, envs, final))
        log_probs = torch.log_softmax(logits, dim=-1)
        steps.append({"obs": obs_t, "actions": actions, "log_probs": log_prob_of(log_probs, actions), "values": values,
                      "next_values": next_values, "env_rewards": torch.tensor(reward, dtype=torch.float32),
                      "terminated": torch.from_numpy(terminated), "truncated": torch.from_numpy(truncated),
                      "expert": obs_t["expert"].long(),
                      "expert_log_prob": log_prob_of(log_probs, obs_t["expert"].long()),
                      "controlled": controlled, "starts": starts, "memory": memory})
        returns, lengths = returns + reward, lengths + 1
        for i in np.flatnonzero(done):
            finished["episode_returns"].append(float(returns[i]))
            finished["episode_lengths"].append(int(lengths[i]))
            finished["episode_successes"].append(bool(info["success"][i]))
        returns[done], lengths[done] = 0.0, 0
        policy.episodes_ended(done, generator)
        memory, starts = next_memory, torch.from_numpy(done)
    collector.obs, collector.memory, collector.starts = obs, memory, starts
    collector.running_return, collector.running_length = returns, lengths
    rollout = {key: torch.stack([s[key] for s in steps]) for key in steps[0] if key not in ("obs", "memory")}
    return {**rollout, **finished, "obs": {k: torch.stack([s["obs"][k] for s in steps]) for k in obs},
            "memory": torch.stack([s["memory"] for s in steps]) if first_memory is not None else None,
            "first_memory": first_memory, "last_obs": tensors(obs), "truncations": truncations}


def stack_of_one(trainer: Trainer):
    """The outputs of a feed-forward network as the group's stacked pass computes them for S = 1."""
    answer = GroupAnswer([trainer])
    return lambda network, obs, memory: (*answer.one(0, network, obs), None)


def own_step(trainer: Trainer):
    """The outputs of a network's own step with its memory (what recurrent networks are answered)."""
    return lambda network, obs, memory: (lambda o: (o[0], o[1], o[3]))(trainer.networks[network].step(obs, memory))


class StackOfOne:
    """Answers coroutine requests with the stack-of-one pass `collect_stacked` uses for S = 1."""

    def __init__(self, trainer: Trainer):
        self.outputs = stack_of_one(trainer)

    def __call__(self, requests: dict) -> dict:
        return {i: (*self.outputs(r.network, r.obs, r.memory)[:2], None, None,
                    self.outputs(r.peer, r.obs, r.memory)[0] if r.peer is not None else None)
                for i, r in requests.items()}


def grouped(trainer: Trainer, state) -> Rollout:
    envs = GroupEnvs([state.collector.env])
    return collect_stacked([state.collector], state.stream.network, [trainer.generator], GroupAnswer([trainer]),
                           envs.step_stacked)[0]


def coroutine(answer):
    def collect(trainer: Trainer, state) -> Rollout:
        collection = state.collector.collection(state.stream.network, trainer.generator)
        return drive_collections([collection], answer(trainer), GroupEnvs([state.collector.env]))[0]
    return collect


def assert_equal(a, b, where: str) -> None:
    if isinstance(a, torch.Tensor):
        assert a.dtype == b.dtype and a.shape == b.shape and torch.equal(a, b), where
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and np.array_equal(a, b), where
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


def assert_collects_as_the_plain_loop(collect, mine: Trainer, theirs: Trainer, outputs) -> int:
    """Two rollouts of every active stream (the second starts from the state the first left)
    against the plain loop on a twin trainer; the number of truncated steps seen."""
    truncated = 0
    for _ in range(2):
        for state_a, state_b in zip(mine.active_streams(), theirs.active_streams()):
            rollout = collect(mine, state_a)
            expected = plain_rollout(state_b.collector, state_b.stream.network, outputs(theirs), theirs.generator)
            assert expected.keys() == {field.name for field in dataclasses.fields(rollout)}
            for name, value in expected.items():
                assert_equal(getattr(rollout, name), value, name)
            assert_equal(state_a.collector.state_dict(), state_b.collector.state_dict(), "collector")
            truncated += len(expected["truncations"])
        assert torch.equal(torch.rand(3, generator=mine.generator), torch.rand(3, generator=theirs.generator))
    return truncated


@pytest.mark.parametrize("algo, truncating", [("ppo", False), ("ppo", True), ("teacher_distill", False),
                                              ("elf", True), ("elf", False)])
def test_group_collection_is_the_plain_loop(algo, truncating):
    mine, theirs = trainers_of(algo, 3, truncating), trainers_of(algo, 3, truncating)
    assert (assert_collects_as_the_plain_loop(grouped, mine, theirs, stack_of_one) > 0) == truncating


@pytest.mark.parametrize("algo", ["ppo", "elf"])
def test_per_seed_collection_is_the_plain_loop(algo):
    mine, theirs = trainers_of(algo, 4, True), trainers_of(algo, 4, True)
    assert assert_collects_as_the_plain_loop(coroutine(StackOfOne), mine, theirs, stack_of_one) > 0


@pytest.mark.parametrize("algo", ["ppo", "elf"])
def test_recurrent_collection_is_the_plain_loop_with_memory(algo):
    config = {**resolve(algo, "monster_room_1", "vizdoom", VIZDOOM).config, "seed": 0}
    mine, theirs = Trainer(config, 0), Trainer(config, 0)
    try:
        turning_in_place(mine)
        turning_in_place(theirs)
        assert mine.streams[0].collector.memory is not None
        assert assert_collects_as_the_plain_loop(coroutine(lambda t: GroupAnswer([t])), mine, theirs, own_step) > 0
    finally:
        mine.close()
        theirs.close()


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
