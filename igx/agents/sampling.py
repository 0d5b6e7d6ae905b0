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


# rows a vector of the widest kernel torch dispatches to on a CPU holds (AVX-512: 16 floats)
VECTOR_ROWS = 16


def log_softmax(logits: torch.Tensor) -> torch.Tensor:
    """torch.log_softmax over the action axis (the last), bit for bit, several times faster.

    PyTorch's CPU kernel over a last axis of a few classes (7 in Minigrid) is slow (~240 µs
    forward on 10 x 256 x 7 logits); over a middle axis it runs the rows side by side in vectors
    (~20 µs) with the same max, exp, sum and log of each row, so the same bits forward and
    backward, where the rows fill whole vectors: a partial vector's rows take scalar code that
    rounds otherwise. So the rows go side by side where their count is a multiple of the widest
    vector (256-row minibatches, 16-env steps); elsewhere, and for bf16 logits (whose two kernels
    round differently), torch's last-axis kernel runs as before. tests/agents/test_sampling.py
    holds it to torch's bits on random logits, on every instruction set torch picks here.
    """
    if logits.dtype != torch.float32 or logits.dim() < 2 or logits.shape[-2] % VECTOR_ROWS:
        return torch.log_softmax(logits, dim=-1)
    return torch.log_softmax(logits.transpose(-1, -2), dim=-2).transpose(-1, -2)


def log_prob(logits: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    return log_softmax(logits).gather(-1, actions.unsqueeze(-1)).squeeze(-1)


def entropy(logits: torch.Tensor) -> torch.Tensor:
    logp = log_softmax(logits)
    return -(logp.exp() * logp).sum(dim=-1)
