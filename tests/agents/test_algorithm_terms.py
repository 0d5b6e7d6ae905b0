"""The algorithm-specific loss, reward and weight terms on hand-made samples."""

import math

import pytest
import torch

from igx.agents import terms, weights
from igx.agents.gae import compute_gae


def mb(**overrides):
    n = 2
    base = dict(logits=torch.zeros(n, 2), values=torch.zeros(n), actions=torch.zeros(n, dtype=torch.long),
                expert=torch.tensor([1, 0]), old_log_prob=torch.zeros(n), old_values=torch.zeros(n),
                advantages=torch.zeros(n), returns=torch.zeros(n), controlled=torch.tensor([True, False]),
                clip_eps=0.2)
    base.update(overrides)
    return terms.MinibatchView(**base)


def test_aux_expert_ce():
    view = mb(aux_logits=torch.tensor([[0.0, math.log(3.0)], [0.0, 0.0]]))
    assert terms.aux_expert_ce(view).tolist() == pytest.approx([-math.log(0.75), -math.log(0.5)], abs=1e-6)


def test_peer_soft_ce_is_cross_entropy_to_the_peer_distribution():
    peer_logits = torch.tensor([[0.0, math.log(3.0)], [0.0, 0.0]])  # (.25, .75) and (.5, .5)
    view = mb(logits=torch.tensor([[0.0, 0.0], [0.0, math.log(3.0)]]), peer=lambda: (peer_logits, torch.zeros(2)))
    expected = [-(0.25 * math.log(0.5) + 0.75 * math.log(0.5)), -(0.5 * math.log(0.25) + 0.5 * math.log(0.75))]
    assert terms.peer_soft_ce(view).tolist() == pytest.approx(expected, abs=1e-6)


def test_advisor_weights_are_pi_aux_of_the_expert_to_the_alpha_and_detached():
    aux = torch.tensor([[0.0, math.log(3.0)], [0.0, 0.0]], requires_grad=True)
    view = mb(aux_logits=aux)
    w, is_mask = weights.advisor_imitation(view, {"advisor_alpha": 10.0})
    assert not is_mask and not w.requires_grad
    assert w.tolist() == pytest.approx([0.75 ** 10, 0.5 ** 10], rel=1e-5)
    rl, _ = weights.advisor_rl(view, {"advisor_alpha": 10.0})
    assert rl.tolist() == pytest.approx([1 - 0.75 ** 10, 1 - 0.5 ** 10], rel=1e-5)


def test_masks_average_over_the_masked_samples_only():
    view = mb(peer=lambda: (torch.zeros(2, 2), torch.tensor([0.9, 0.75])))
    gate = weights.peer_gate(view, {"winning_threshold": 0.75})  # strict >: only the first
    assert gate[0].tolist() == [1.0, 0.0] and gate[1]
    assert weights.reduce(torch.tensor([4.0, 100.0]), gate).item() == pytest.approx(4.0 / (1 + 1e-6))
    control = weights.own_control(view, {})
    assert weights.reduce(torch.tensor([3.0, 50.0]), control).item() == pytest.approx(3.0, rel=1e-5)
    assert weights.reduce(torch.tensor([1.0, 3.0]), (torch.tensor([0.5, 0.5]), False)).item() == 1.0


def rollout_view(**overrides):
    base = dict(env_rewards=torch.tensor([[0.0, 1.0]]), actions=torch.tensor([[2, 3]]), expert=torch.tensor([[2, 1]]),
                expert_log_prob=torch.tensor([[-0.5, -2.0]]), terminated=torch.tensor([[False, True]]))
    base.update(overrides)
    return terms.RolloutView(**base)


def test_expert_match_and_expert_log_prob_rewards():
    view = rollout_view()
    assert terms.expert_match(view).tolist() == [[1.0, -1.0]]
    assert terms.expert_log_prob(view).tolist() == [[-0.5, -2.0]]  # per env: not averaged over envs


def test_peer_value_shaping_is_zero_on_terminal_steps():
    view = rollout_view(peer_values=lambda: (torch.tensor([[0.2, 0.4]]), torch.tensor([[0.7, 0.9]])))
    assert terms.peer_value_shaping(view)[0].tolist() == pytest.approx([0.5, 0.0])


def stream_batch(algo: str, env_r, logp_e, values, next_values, done):
    """The trainer's shaped rewards and advantages for a hand-made (T, N) rollout of `algo`."""
    from igx.agents.config import resolve
    from igx.agents.rollout import Rollout
    from igx.agents.trainer import Trainer

    config = resolve(algo, "example_1", "graph", {}).config
    trainer = Trainer({**config, "seed": 0}, 0)
    shape = tuple(env_r.shape)
    rollout = Rollout(obs={}, actions=torch.zeros(shape, dtype=torch.long), log_probs=torch.zeros(shape), values=values,
                      next_values=next_values, env_rewards=env_r, terminated=done, truncated=torch.zeros_like(done),
                      expert=torch.ones(shape, dtype=torch.long), expert_log_prob=logp_e,
                      controlled=torch.ones(shape, dtype=torch.bool), last_obs={}, truncations=[])
    return trainer.advantages(trainer.streams[0], rollout)


def test_n_distill_skip_immediate_reward_against_hand_computation():
    """r~_t = r_t + c * logpi(a_E); after GAE, A_t - c * logpi_t(a_E): only future CE terms stay."""

    env_r, logp_e, c = torch.tensor([[0.0], [1.0]]), torch.tensor([[-1.0], [-3.0]]), 0.05
    values, next_values = torch.tensor([[0.1], [0.2]]), torch.tensor([[0.2], [0.0]])
    done = torch.tensor([[False], [True]])
    shaped = env_r + c * logp_e
    advantages, _ = compute_gae(shaped, values, next_values, done, torch.zeros_like(done), 0.99, 0.95)
    # by hand: d1 = (1 - .15) - .2 = .65, A1 = .65, then minus c*logp_1: .65 + .15 = .80 = r_1 - V_1
    # d0 = -.05 + .99*.2 - .1 = .048, A0 = .048 + .9405*.65 = .659325, plus .05 -> .709325
    skipped = advantages - c * logp_e
    assert skipped.squeeze(1).tolist() == pytest.approx([0.709325, 0.8], abs=1e-6)
    # and the trainer applies exactly this transform to a rollout with these records
    batch = stream_batch("n_distill_r", env_r, logp_e, values, next_values, done)
    rewards, trainer_advantages, returns = batch.rewards, batch.advantages, batch.returns
    assert rewards.squeeze(1).tolist() == pytest.approx([-0.05, 0.85])
    assert trainer_advantages.squeeze(1).tolist() == pytest.approx([0.709325, 0.8], abs=1e-6)
    assert returns.squeeze(1).tolist() == pytest.approx([0.809325, 1.0], abs=1e-6)


def test_the_original_n_distill_reward_is_the_mean_over_a_steps_envs():
    """n_distill_r_env_mean (the original's mean-reduced CE): every env of a step gets the mean of
    that step's log pi(a_E), and that mean is what the skip takes out of the advantage."""

    assert terms.expert_log_prob_env_mean(rollout_view()).tolist() == [[-1.25, -1.25]]
    env_r, logp_e, c = torch.tensor([[0.0, 0.0], [1.0, 0.0]]), torch.tensor([[-1.0, -3.0], [-2.0, -4.0]]), 0.05
    values, next_values = torch.tensor([[0.1, 0.3], [0.2, 0.1]]), torch.tensor([[0.2, 0.1], [0.0, 0.0]])
    done = torch.tensor([[False, False], [True, True]])
    mean = torch.tensor([[-2.0, -2.0], [-3.0, -3.0]])
    shaped = env_r + c * mean  # by hand: [[-0.1, -0.1], [0.85, -0.15]]
    assert shaped.flatten().tolist() == pytest.approx([-0.1, -0.1, 0.85, -0.15])
    expected, _ = compute_gae(shaped, values, next_values, done, torch.zeros_like(done), 0.99, 0.95)
    batch = stream_batch("n_distill_r_env_mean", env_r, logp_e, values, next_values, done)
    assert batch.rewards.flatten().tolist() == pytest.approx(shaped.flatten().tolist())
    assert batch.advantages.flatten().tolist() == pytest.approx((expected - c * mean).flatten().tolist(), abs=1e-6)
    default = stream_batch("n_distill_r", env_r, logp_e, values, next_values, done)  # a control: the default differs
    assert default.rewards.flatten().tolist() == pytest.approx((env_r + c * logp_e).flatten().tolist())
