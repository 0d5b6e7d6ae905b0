"""GAE against hand-computed values, with terminations and truncations told apart."""

import pytest
import torch

from igx.agents.gae import compute_gae

GAMMA, LAM = 0.9, 0.5


def column(*values, dtype=torch.float32):
    return torch.tensor(values, dtype=dtype).unsqueeze(1)  # (T, N=1)


def run(terminated=(False, False, False), truncated=(False, False, False), next_values=(0.4, 0.3, 0.7)):
    return compute_gae(
        rewards=column(1.0, 0.0, 2.0),
        values=column(0.5, 0.4, 0.3),
        next_values=column(*next_values),
        terminated=column(*terminated, dtype=torch.bool),
        truncated=column(*truncated, dtype=torch.bool),
        gamma=GAMMA,
        lam=LAM,
    )


def test_gae_without_episode_end():
    # d0 = 1 + .9*.4 - .5 = .86; d1 = .27 - .4 = -.13; d2 = 2 + .63 - .3 = 2.33
    # A2 = 2.33; A1 = -.13 + .45*2.33 = .9185; A0 = .86 + .45*.9185 = 1.273325
    advantages, returns = run()
    assert advantages.squeeze(1).tolist() == pytest.approx([1.273325, 0.9185, 2.33], abs=1e-6)
    assert returns.squeeze(1).tolist() == pytest.approx([1.773325, 1.3185, 2.63], abs=1e-6)


def test_termination_stops_bootstrap_and_propagation():
    # d1 = 0 + 0 - .4 = -.4 (no bootstrap), A1 = -.4 (no look-ahead), A0 = .86 + .45*(-.4) = .68
    advantages, _ = run(terminated=(False, True, False))
    assert advantages.squeeze(1).tolist() == pytest.approx([0.68, -0.4, 2.33], abs=1e-6)


def test_truncation_bootstraps_from_final_observation_but_stops_propagation():
    # the final observation's value .6 replaces V(s_2): d1 = .9*.6 - .4 = .14, A1 = .14, A0 = .86 + .45*.14
    advantages, _ = run(truncated=(False, True, False), next_values=(0.4, 0.6, 0.7))
    assert advantages.squeeze(1).tolist() == pytest.approx([0.923, 0.14, 2.33], abs=1e-6)


def test_envs_are_independent_columns():
    rewards = torch.tensor([[1.0, 0.0], [0.0, 1.0]])
    values = torch.zeros(2, 2)
    done = torch.tensor([[False, True], [False, False]])
    advantages, _ = compute_gae(rewards, values, torch.zeros(2, 2), done, torch.zeros(2, 2, dtype=torch.bool), 1.0, 1.0)
    assert advantages.tolist() == [[1.0, 0.0], [0.0, 1.0]]


def torch_recursion(rewards, values, next_values, terminated, truncated, gamma, lam):
    """The recursion as tensor operations, the form every igx run before the numpy loop used."""
    not_terminated = 1.0 - terminated.float()
    continues = 1.0 - (terminated | truncated).float()
    deltas = rewards + gamma * next_values * not_terminated - values
    advantages, running = torch.zeros_like(rewards), torch.zeros_like(rewards[0])
    for t in reversed(range(rewards.shape[0])):
        running = deltas[t] + gamma * lam * continues[t] * running
        advantages[t] = running
    return advantages, values + advantages


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_the_loop_gives_the_tensor_recursions_bits(dtype):
    """Advantages are bit-identical to the tensor form's (runs of older versions reproduce), on
    rollouts with terminations, truncations and rewards of many scales."""
    generator = torch.Generator().manual_seed(7)
    for trial in range(50):
        shape = (128, 16)
        scale = 10.0 ** (trial % 7 - 3)
        inputs = dict(rewards=(torch.randn(shape, generator=generator) * scale).to(dtype),
                      values=torch.randn(shape, generator=generator).to(dtype),
                      next_values=torch.randn(shape, generator=generator).to(dtype),
                      terminated=torch.rand(shape, generator=generator) < 0.1,
                      truncated=torch.rand(shape, generator=generator) < 0.05, gamma=0.99, lam=0.95)
        mine, expected = compute_gae(**inputs), torch_recursion(**inputs)
        assert mine[0].dtype == dtype
        assert torch.equal(mine[0], expected[0]) and torch.equal(mine[1], expected[1])
