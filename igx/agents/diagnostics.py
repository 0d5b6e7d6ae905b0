"""Per-update diagnostics of a stream's learning, recorded beside its losses (`diag/...` metrics).

What a reader needs to see why an update went wrong: PPO's approximate KL (Schulman's
(r - 1) - log r estimator) and clip fraction, the policy's entropy, the gradient norm before
clipping (mean and largest over the update's minibatches), the share of samples each loss weight
lets through (ELF's gate, the follower's own steps, ADVISOR's imitation weight), and, from the
rollout, the advantages' and each reward term's scale, the stream's own value estimates and ELF's
switching horizon H.

Every number is a detached reduction of tensors the update computes anyway: recording them
changes no result (tests/agents/test_together.py and the exact-resume tests hold as before).
"""

from __future__ import annotations

import numpy as np
import torch

from igx.agents.rollout import Rollout
from igx.agents.terms import REWARD_TERMS, MinibatchView, RolloutView

PREFIX = "diag/"


class UpdateStats:
    """Sums over an update's minibatches of per-seed values: (S,) tensors, or scalars for one net."""

    def __init__(self):
        self.sums: dict[str, torch.Tensor] = {}
        self.peaks: dict[str, torch.Tensor] = {}
        self.steps = 0

    def add(self, name: str, value: torch.Tensor) -> None:
        value = value.detach().float()
        self.sums[name] = self.sums[name] + value if name in self.sums else value.clone()

    def peak(self, name: str, value: torch.Tensor) -> None:
        value = value.detach().float()
        self.peaks[name] = torch.maximum(self.peaks[name], value) if name in self.peaks else value.clone()

    @torch.no_grad()
    def minibatch(self, mb: MinibatchView, terms: dict, weights: dict, grad_norms: torch.Tensor) -> None:
        """One minibatch step: `weights` maps a weight's name to (values, is_mask)."""
        if "ppo_clip" in terms:
            log_ratio = mb.action_log_prob() - mb.old_log_prob
            ratio = torch.exp(log_ratio)
            self.add("approx_kl", ((ratio - 1.0) - log_ratio).mean(dim=-1))
            self.add("clip_fraction", ((ratio - 1.0).abs() > mb.clip_eps).float().mean(dim=-1))
        self.add("entropy", mb.entropy().mean(dim=-1))
        self.add("grad_norm", grad_norms)
        self.peak("grad_norm_max", grad_norms)
        for name, (values, _) in weights.items():
            self.add(f"{name}_share", values.float().mean(dim=-1))
        self.steps += 1

    def per_seed(self, seeds: int) -> list[dict[str, float]]:
        """Each seed's means over the minibatches (peaks as they are)."""
        steps = max(self.steps, 1)
        out: list[dict[str, float]] = [{} for _ in range(seeds)]
        for name, total in self.sums.items():
            for seed, value in enumerate(total.reshape(-1).tolist() if total.dim() else [float(total)] * seeds):
                out[seed][PREFIX + name] = value / steps
        for name, top in self.peaks.items():
            for seed, value in enumerate(top.reshape(-1).tolist() if top.dim() else [float(top)] * seeds):
                out[seed][PREFIX + name] = value
        return out


def weights_by_name(stream_losses, weights: dict) -> dict:
    """{weight name: (values, is_mask)} from the update's {term name: weight} (one entry per name)."""
    return {term.weight: weights[term.name] for term in stream_losses if term.weight and term.name in weights}


@torch.no_grad()
def rollout_stats(view: RolloutView, reward_terms, values: torch.Tensor, advantages: torch.Tensor,
                  policy) -> dict[str, float]:
    """The rollout's scales, computed before the stream learns from it (ELF's shaping is read from
    the pre-update follower, as the update uses it: `view.peer_values` is cached)."""
    stats = {"advantage_mean": float(advantages.mean()), "advantage_std": float(advantages.std()),
             "advantage_abs_max": float(advantages.abs().max()), "value_mean": float(values.mean())}
    for term in reward_terms:
        if term.name == "env_reward":
            continue
        values_of_term = REWARD_TERMS[term.name](view)
        stats[f"reward/{term.name}_mean"] = float(values_of_term.mean())
        stats[f"reward/{term.name}_abs_mean"] = float(values_of_term.abs().mean())
    horizon = getattr(policy, "horizon", None)
    if horizon is not None:
        stats["switch_horizon"] = float(horizon)
    return {PREFIX + name: value for name, value in stats.items()}


def episode_metrics(rollout: Rollout, rewards: torch.Tensor) -> dict[str, float]:
    """The `train/` metrics of a stream's rollout: its shaped rewards and the episodes it finished."""
    metrics = {"train/reward_mean": float(rewards.mean())}
    if rollout.episode_returns:
        metrics["train/return_mean"] = float(np.mean(rollout.episode_returns))
        metrics["train/episode_length_mean"] = float(np.mean(rollout.episode_lengths))
        metrics["train/success_rate"] = float(np.mean(rollout.episode_successes))
    return metrics
