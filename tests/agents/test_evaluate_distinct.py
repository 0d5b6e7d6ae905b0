"""Evaluation computes the policy once per distinct input: the keys must tell inputs apart exactly.

`input_keys` is equal for two rows exactly where everything the network reads is equal, so the
logits of the distinct rows, spread back, are the logits of the whole batch; the policy head alone
gives the logits `outputs` gives.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

import environments
from igx.agents.evaluate import policy_logits
from igx.agents.nets import GraphActorCritic, MinigridActorCritic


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
        distinct, memory = policy_logits(net, obs, None)
        full = net.outputs({k: torch.from_numpy(v) for k, v in obs.items()})[0]
    assert memory is None
    torch.testing.assert_close(distinct, full, rtol=1e-5, atol=1e-5)


def test_the_policy_head_alone_gives_the_logits_of_outputs():
    net = MinigridActorCritic(7, aux_policy=True)
    obs = {k: torch.from_numpy(v) for k, v in visited_observations("late_explore", 8, 5).items()}
    with torch.no_grad():
        assert torch.equal(net.policy_logits(obs), net.outputs(obs)[0])
