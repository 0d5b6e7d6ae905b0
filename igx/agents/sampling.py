"""Action sampling from an explicit torch generator, so a run's randomness is its own."""

from __future__ import annotations

import torch


def sample_actions(logits: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """One categorical draw per row by inverting the CDF with a uniform from `generator`."""
    return sample_stacked(logits.unsqueeze(0), [generator])[0]


def sample_stacked(logits: torch.Tensor, generators: list[torch.Generator]) -> torch.Tensor:
    """`sample_actions` for S seeds at once: logits (S, N, A), seed s drawing its N uniforms from
    generators[s], exactly the numbers it draws alone; the inversion runs once for all seeds."""
    probs = torch.softmax(logits, dim=-1)
    rows = (logits.shape[1], 1)
    uniform = torch.stack([torch.rand(rows, generator=generator, dtype=probs.dtype) for generator in generators])
    actions = (probs.cumsum(dim=-1) < uniform).sum(dim=-1)
    return actions.clamp_max(logits.shape[-1] - 1)


def log_prob(logits: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    return torch.log_softmax(logits, dim=-1).gather(-1, actions.unsqueeze(-1)).squeeze(-1)


def entropy(logits: torch.Tensor) -> torch.Tensor:
    logp = torch.log_softmax(logits, dim=-1)
    return -(logp.exp() * logp).sum(dim=-1)
