"""Loss and reward terms: small named functions returning one value per sample.

The algorithm table (``igx.agents.spec``) names these terms and their coefficients; the combiner
``weighted_loss`` weighs and sums them. Every loss term is *minimised*: the entropy bonus is
written as ``-H`` so that its coefficient stays positive, as the papers write it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import torch

from igx.agents.sampling import entropy, log_prob


@dataclass
class MinibatchView:
    """What a loss term may read: the network's outputs now and the rollout's records."""

    logits: torch.Tensor
    values: torch.Tensor
    actions: torch.Tensor
    expert: torch.Tensor
    old_log_prob: torch.Tensor
    old_values: torch.Tensor
    advantages: torch.Tensor
    returns: torch.Tensor
    clip_eps: float


def ppo_clip(mb: MinibatchView) -> torch.Tensor:
    """-min(rho A, clip(rho, 1-eps, 1+eps) A); advantages are not normalised (as the original)."""
    ratio = torch.exp(log_prob(mb.logits, mb.actions) - mb.old_log_prob)
    clipped = torch.clamp(ratio, 1.0 - mb.clip_eps, 1.0 + mb.clip_eps)
    return -torch.min(ratio * mb.advantages, clipped * mb.advantages)


def value_clipped(mb: MinibatchView) -> torch.Tensor:
    """max((V - R)^2, (V_old + clip(V - V_old, -eps, eps) - R)^2), no 1/2 inside."""
    clipped = mb.old_values + torch.clamp(mb.values - mb.old_values, -mb.clip_eps, mb.clip_eps)
    return torch.max((mb.values - mb.returns) ** 2, (clipped - mb.returns) ** 2)


def entropy_bonus(mb: MinibatchView) -> torch.Tensor:
    return -entropy(mb.logits)


def expert_ce(mb: MinibatchView) -> torch.Tensor:
    """Cross-entropy of the learner's policy to the expert's action label (hard one-hot)."""
    return -log_prob(mb.logits, mb.expert)


LOSS_TERMS: dict[str, Callable[[MinibatchView], torch.Tensor]] = {
    "ppo_clip": ppo_clip,
    "value_clipped": value_clipped,
    "entropy_bonus": entropy_bonus,
    "expert_ce": expert_ce,
}


@dataclass
class RolloutView:
    """What a reward term may read: the rollout's (T, N) records."""

    env_rewards: torch.Tensor
    actions: torch.Tensor
    expert: torch.Tensor


def env_reward(rollout: RolloutView) -> torch.Tensor:
    return rollout.env_rewards


REWARD_TERMS: dict[str, Callable[[RolloutView], torch.Tensor]] = {
    "env_reward": env_reward,
}


def weighted_loss(
    terms: dict[str, torch.Tensor], coefficients: dict[str, float]
) -> torch.Tensor:
    """sum_k coef_k * mean(term_k): the one combiner of every algorithm."""
    total = torch.zeros(())
    for name, values in terms.items():
        total = total + coefficients[name] * values.mean()
    return total


def shaped_reward(
    rollout: RolloutView, rewards: tuple, config: dict
) -> torch.Tensor:
    """sum_k coef_k * reward_term_k (per step, per env); zero for streams without reward terms."""
    total = torch.zeros_like(rollout.env_rewards)
    for term in rewards:
        total = total + float(config[term.coef]) * REWARD_TERMS[term.name](rollout)
    return total
