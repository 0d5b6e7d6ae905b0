"""Loss and reward terms: small named functions returning one value per sample.

The algorithm table (`igx.agents.spec`) names these terms and their coefficients; `weighted_loss`
weighs and sums them. Every loss term is *minimised*: the entropy bonus is written `-H` so that
its coefficient stays positive, as the papers write it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping

import torch

from igx.agents.sampling import entropy, log_prob, log_softmax

Outputs = tuple[torch.Tensor, torch.Tensor]  # (logits, values)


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
    controlled: torch.Tensor  # True where this stream's own network chose the action
    clip_eps: float
    aux_logits: torch.Tensor | None = None
    peer: Callable[[], Outputs] | None = None  # the peer network on these observations, no gradient
    computed: dict = field(default_factory=dict, repr=False)  # `shared` values, by name

    def shared(self, name: str, compute: Callable[[], torch.Tensor]) -> torch.Tensor:
        """`compute()`, computed once per minibatch for the loss terms and the diagnostics alike
        (the per-sample log-probability of the action taken and the entropy: each a log-softmax
        over the action axis, one of a step's costliest small ops).

        Only a gradient-free reader (the diagnostics, under no_grad) is handed a value computed
        before; a loss term always gets the value it computes itself, so each term keeps its own
        node in the graph and the gradients are summed exactly as without the cache. The
        diagnostics run after the terms: they read the terms' values, identical to a recomputation.
        """
        if not torch.is_grad_enabled() and name in self.computed:
            return self.computed[name]
        value = compute()
        self.computed[name] = value
        return value

    def action_log_prob(self) -> torch.Tensor:
        return self.shared("action_log_prob", lambda: log_prob(self.logits, self.actions))

    def entropy(self) -> torch.Tensor:
        return self.shared("entropy", lambda: entropy(self.logits))


def ppo_clip(mb: MinibatchView) -> torch.Tensor:
    """-min(rho A, clip(rho, 1-eps, 1+eps) A); advantages are not normalised (as the original)."""
    ratio = torch.exp(mb.action_log_prob() - mb.old_log_prob)
    clipped = torch.clamp(ratio, 1.0 - mb.clip_eps, 1.0 + mb.clip_eps)
    return -torch.min(ratio * mb.advantages, clipped * mb.advantages)


def value_clipped(mb: MinibatchView) -> torch.Tensor:
    """max((V - R)^2, (V_old + clip(V - V_old, -eps, eps) - R)^2), no 1/2 inside."""
    clipped = mb.old_values + torch.clamp(mb.values - mb.old_values, -mb.clip_eps, mb.clip_eps)
    return torch.max((mb.values - mb.returns) ** 2, (clipped - mb.returns) ** 2)


def entropy_bonus(mb: MinibatchView) -> torch.Tensor:
    return -mb.entropy()


def expert_ce(mb: MinibatchView) -> torch.Tensor:
    """Cross-entropy of the learner's policy to the expert's action label (hard one-hot)."""
    return -log_prob(mb.logits, mb.expert)


def aux_expert_ce(mb: MinibatchView) -> torch.Tensor:
    """ADVISOR's auxiliary head imitates the expert."""
    return -log_prob(mb.aux_logits, mb.expert)


def peer_soft_ce(mb: MinibatchView) -> torch.Tensor:
    """ELF's explorer: soft cross-entropy to the (just updated) follower's whole distribution."""
    peer_logits, _ = mb.peer()
    target = torch.softmax(peer_logits, dim=-1)
    return -(target * log_softmax(mb.logits)).sum(dim=-1)


LOSS_TERMS: dict[str, Callable[[MinibatchView], torch.Tensor]] = {
    "ppo_clip": ppo_clip,
    "value_clipped": value_clipped,
    "entropy_bonus": entropy_bonus,
    "expert_ce": expert_ce,
    "aux_expert_ce": aux_expert_ce,
    "peer_soft_ce": peer_soft_ce,
}


@dataclass
class RolloutView:
    """What a reward term may read: the rollout's (T, N) records, computed at collection time."""

    env_rewards: torch.Tensor
    actions: torch.Tensor
    expert: torch.Tensor
    expert_log_prob: torch.Tensor  # log pi_behaviour(a_E | s_t)
    terminated: torch.Tensor
    peer_values: Callable[[], Outputs] | None = None  # (V_peer(s_t), V_peer(s_{t+1})) before any update


def env_reward(rollout: RolloutView) -> torch.Tensor:
    return rollout.env_rewards


def expert_match(rollout: RolloutView) -> torch.Tensor:
    """+1 where the action taken is the expert's, -1 elsewhere (scaled by its coefficient)."""
    return (rollout.actions == rollout.expert).float() * 2.0 - 1.0


def expert_log_prob(rollout: RolloutView) -> torch.Tensor:
    """log pi(a_E | s_t) = -CE_t, per env (N-Distill+R, COSIL)."""
    return rollout.expert_log_prob


def expert_log_prob_env_mean(rollout: RolloutView) -> torch.Tensor:
    """The mean over a step's envs of log pi(a_E | s_t), every env given that one value: N-Distill+R's
    reward as the original computed it (a cross-entropy with the default mean reduction)."""
    return rollout.expert_log_prob.mean(dim=1, keepdim=True).expand_as(rollout.expert_log_prob)


def peer_value_shaping(rollout: RolloutView) -> torch.Tensor:
    """ELF: V_F(s_{t+1}) - V_F(s_t), undiscounted, zeroed on terminal steps (s_{t+1} would be the
    next episode's start); a truncated step uses the true final observation for s_{t+1}."""
    current, following = rollout.peer_values()
    return (following - current) * (~rollout.terminated).float()


REWARD_TERMS: dict[str, Callable[[RolloutView], torch.Tensor]] = {
    "env_reward": env_reward,
    "expert_match": expert_match,
    "expert_log_prob": expert_log_prob,
    "expert_log_prob_env_mean": expert_log_prob_env_mean,
    "peer_value_shaping": peer_value_shaping,
}


def weighted_rewards(rollout: RolloutView, rewards: tuple, coefficients: Mapping[str, float],
                     names: tuple | None) -> torch.Tensor:
    """sum_k coefficients[coef_k] * term_k over the reward terms (those in `names`, unless None)."""
    total = torch.zeros_like(rollout.env_rewards)
    for term in rewards:
        if names is None or term.name in names:
            total = total + coefficients[term.coef] * REWARD_TERMS[term.name](rollout)
    return total


def once(compute: Callable[[], Outputs]) -> Callable[[], Outputs]:
    """`compute`, called at most once: later calls return the first result (the peer's outputs a
    term reads, computed only where a term reads them)."""
    cache: list = []

    def cached():
        if not cache:
            cache.append(compute())
        return cache[0]

    return cached
