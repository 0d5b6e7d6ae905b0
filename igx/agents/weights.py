"""Per-sample weights of loss terms, and the one combiner that weighs and sums the terms.

A weight is either a soft weight (the term's mean of w * term) or a mask (the term is averaged
over the masked samples only, as the original normalised ELF's gated and masked terms).
"""

from __future__ import annotations

from typing import Callable, Mapping

import torch

from igx.agents.sampling import log_prob
from igx.agents.terms import MinibatchView

MASK_EPS = 1e-6
Weight = tuple[torch.Tensor, bool]  # (weights, is_mask)


def advisor_imitation_weight(mb: MinibatchView, coefficients: Mapping[str, float]) -> torch.Tensor:
    """w = pi_aux(a_E)^alpha = exp(-alpha KL(onehot(a_E) || pi_aux)), detached (docs/decisions.md
    "ADVISOR's weight is detached")."""
    return torch.exp(coefficients["advisor_alpha"] * log_prob(mb.aux_logits, mb.expert)).detach()


def advisor_imitation(mb: MinibatchView, coefficients: Mapping[str, float]) -> Weight:
    return advisor_imitation_weight(mb, coefficients), False


def advisor_rl(mb: MinibatchView, coefficients: Mapping[str, float]) -> Weight:
    return 1.0 - advisor_imitation_weight(mb, coefficients), False


def own_control(mb: MinibatchView, coefficients: Mapping[str, float]) -> Weight:
    """ELF's follower learns values only where it was in control (on-policy returns)."""
    return mb.controlled.float(), True


def peer_gate(mb: MinibatchView, coefficients: Mapping[str, float]) -> Weight:
    """ELF's gate: imitate the follower where its value says it wins (strict >, as the code)."""
    _, peer_values = mb.peer()
    return (peer_values > coefficients["winning_threshold"]).float(), True


WEIGHTS: dict[str, Callable[[MinibatchView, Mapping[str, float]], Weight]] = {
    "advisor_imitation": advisor_imitation,
    "advisor_rl": advisor_rl,
    "own_control": own_control,
    "peer_gate": peer_gate,
}


def reduce(values: torch.Tensor, weight: Weight | None) -> torch.Tensor:
    """Over the last axis: (B,) -> a scalar, or stacked seeds (S, B) -> one value per seed."""
    if weight is None:
        return values.mean(dim=-1)
    w, is_mask = weight
    if is_mask:
        return (w * values).sum(dim=-1) / (w.sum(dim=-1) + MASK_EPS)
    return (w * values).mean(dim=-1)


def weighted_loss(terms: dict[str, torch.Tensor], coefficients: dict[str, float],
                  weights: dict[str, Weight | None] | None = None) -> torch.Tensor:
    """sum_k coef_k * reduce(term_k, weight_k): the one combiner of every algorithm."""
    total = torch.zeros(())
    for name, values in terms.items():
        total = total + coefficients[name] * reduce(values, (weights or {}).get(name))
    return total
