"""Evaluation computes the policy once per distinct input: the keys must tell inputs apart exactly.

`input_keys` is equal for two rows exactly where everything the network reads is equal, so the
logits of the distinct rows, spread back, are the logits of the whole batch; an evaluation's table
(`EvalLogits`) runs the network only on inputs none of its earlier steps showed; the policy head
alone gives the logits `outputs` gives.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

import environments
from igx.agents.evaluate import EvalLogits, evaluate
from igx.agents.nets import GraphActorCritic, MinigridActorCritic
from igx.agents.sampling import sample_actions


def visited_observations(env_id: str, envs: int, steps: int) -> dict[str, np.ndarray]:
    """Observations of `envs` envs under random actions, `steps` steps of them stacked as rows."""
    env = environments.make_vec(env_id, list(range(envs)))
    rng = np.random.default_rng(0)
    seen = [env.reset()]
    for _ in range(steps):
        seen.append(env.step(rng.integers(0, env.num_actions, size=envs))[0])
    return {key: np.concatenate([obs[key] for obs in seen]) for key in seen[0]}


def read_by(network, obs: dict[str, np.ndarray]) -> np.ndarray:
    """Everything the network reads of each row, as one byte string per row."""
    if isinstance(network, MinigridActorCritic):
        parts = [obs["image"][..., :2].reshape(len(obs["image"]), -1), obs["observed_color"].reshape(-1, 1)]
    else:
        parts = [obs["node"].reshape(-1, 1), obs["knowledge"].reshape(-1, 1)]
    rows = np.concatenate([p.astype(np.int64) for p in parts], axis=1)
    return np.array([row.tobytes() for row in rows])


@pytest.mark.parametrize("env_id, network", [
    ("late_explore", lambda env: MinigridActorCritic(env.num_actions)),
    ("open", lambda env: MinigridActorCritic(env.num_actions)),
    ("example_4", lambda env: GraphActorCritic(env.num_actions, int(env.num_nodes))),
])
def test_equal_keys_exactly_where_the_network_reads_equal_inputs(env_id, network):
    net = network(environments.make_vec(env_id, [0]))
    obs = visited_observations(env_id, 64, 40)
    keys, inputs = net.input_keys(obs), read_by(net, obs)
    pairs = set(zip(keys.tolist(), inputs.tolist()))
    assert len(pairs) == len(set(keys.tolist())) == len(set(inputs.tolist()))  # a bijection
    assert 1 < len(pairs) < len(keys)  # the batch repeats inputs: there is something to save

    with torch.no_grad():
        distinct = EvalLogits(net)(obs)
        full = net.outputs({k: torch.from_numpy(v) for k, v in obs.items()})[0]
    torch.testing.assert_close(distinct, full, rtol=1e-5, atol=1e-5)


def test_the_policy_head_alone_gives_the_logits_of_outputs():
    net = MinigridActorCritic(7, aux_policy=True)
    obs = {k: torch.from_numpy(v) for k, v in visited_observations("late_explore", 8, 5).items()}
    with torch.no_grad():
        assert torch.equal(net.policy_logits(obs), net.outputs(obs)[0])


class CountingRows:
    """A network that counts the rows its policy head runs on."""

    def __init__(self, network):
        self.network, self.rows = network, []

    def input_keys(self, obs):
        return self.network.input_keys(obs)

    def policy_logits(self, obs):
        self.rows.append(len(next(iter(obs.values()))))
        return self.network.policy_logits(obs)


@pytest.mark.parametrize("env_id", ["late_explore", "open"])
def test_an_evaluation_runs_the_network_once_per_input_of_all_its_steps(env_id):
    """Step by step the table answers what a full pass would, and over all the steps the network
    ran on each distinct input exactly once."""
    net = MinigridActorCritic(environments.make_vec(env_id, [0]).num_actions)
    counting = CountingRows(net)
    table = EvalLogits(counting)
    env, rng, seen = environments.make_vec(env_id, list(range(64))), np.random.default_rng(1), set()
    obs = env.reset()
    for step in range(30):
        rows = np.flatnonzero(rng.random(64) < 0.7)  # as an evaluation's envs drop out when done
        picked = {k: v[rows] for k, v in obs.items()}
        with torch.no_grad():
            logits = table(picked)
            full = net.policy_logits({k: torch.from_numpy(v) for k, v in picked.items()})
        torch.testing.assert_close(logits, full, rtol=1e-5, atol=1e-5)
        seen |= set(net.input_keys(picked).tolist())
        assert sum(counting.rows) == len(seen)  # every distinct input once, no input twice
        obs = env.step(rng.integers(0, env.num_actions, size=64))[0]
    assert len(counting.rows) < 30  # steps that show nothing new run no network


def reference_evaluation(network, env, generator: torch.Generator) -> tuple[list, list, list]:
    """The plainest evaluation: every active env's logits from a full pass, one env at a time
    booked; each env runs one episode (the returns, lengths, successes in the order they end)."""
    n = env.num_envs
    remaining, obs = np.ones(n, dtype=bool), env.reset()
    running, length, returns, lengths, successes = np.zeros(n), np.zeros(n, dtype=np.int64), [], [], []
    while remaining.any():
        rows = np.flatnonzero(remaining)
        actions = np.zeros(n, dtype=np.int64)
        with torch.no_grad():
            logits = network.policy_logits({k: torch.from_numpy(v[rows]) for k, v in obs.items()})
        actions[rows] = sample_actions(logits, generator).numpy()
        obs, reward, terminated, truncated, info = env.step(actions)
        for i in rows:
            running[i] += reward[i]
            length[i] += 1
            if terminated[i] or truncated[i]:
                returns.append(running[i]), lengths.append(length[i]), successes.append(bool(info["success"][i]))
                remaining[i] = False
    return returns, lengths, successes


@pytest.mark.parametrize("env_id", ["late_explore", "open"])
def test_an_evaluation_books_what_the_plainest_evaluation_books(env_id):
    """512 envs, one whole episode each, the same envs and generator: the same episodes."""
    def env_and_generator():
        return (environments.make_vec(env_id, [np.random.SeedSequence([3, 1, j]) for j in range(512)]),
                torch.Generator().manual_seed(5))

    torch.manual_seed(0)
    net = MinigridActorCritic(7)
    result = evaluate(net, *env_and_generator(), 8192, 512)
    returns, lengths, successes = reference_evaluation(net, *env_and_generator())
    assert result.episodes == len(returns) == 512
    assert result.frames == 8192
    assert result.return_mean == float(np.mean(returns)) and result.return_std == float(np.std(returns))
    assert result.episode_length_mean == float(np.mean(lengths))
    assert result.success_rate == float(np.mean(successes))
    assert len(set(lengths)) > 1  # episodes end at different steps: the booking order is exercised
