"""The action-axis log-softmax: torch's own, bit for bit, on the layouts igx feeds it."""

import os
import subprocess
import sys

import pytest
import torch

from igx.agents.sampling import entropy, log_prob, log_softmax

# rows in whole vectors (the transposed kernel) and not (torch's last-axis kernel)
SHAPES = [(10, 256, 7), (10, 16, 7), (1, 256, 7), (4, 32, 7), (256, 7), (16, 7), (10, 16, 3), (2, 5, 16, 7),
          (2, 5, 8, 7), (3, 24, 7), (10, 100, 7), (1, 7)]


def logits_of(shape, seed: int, scale: float) -> torch.Tensor:
    generator = torch.Generator().manual_seed(seed)
    logits = torch.randn(*shape, generator=generator) * scale
    # a masked action as the bench's bounded policy writes it, and ties
    logits[..., 0] = -1e4 if seed % 2 else logits[..., 1]
    return logits


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("scale", [0.01, 1.0, 30.0])
def test_log_softmax_is_torchs_bit_for_bit_forward_and_backward(shape, scale):
    for seed in range(4):
        logits = logits_of(shape, seed, scale).requires_grad_()
        upstream = torch.randn(shape, generator=torch.Generator().manual_seed(100 + seed))
        ours, theirs = log_softmax(logits), torch.log_softmax(logits, dim=-1)
        assert torch.equal(ours, theirs)
        grad_ours, = torch.autograd.grad(ours, logits, upstream)
        grad_theirs, = torch.autograd.grad(theirs, logits, upstream)
        assert torch.equal(grad_ours, grad_theirs)


def test_bf16_and_single_rows_take_torchs_own_kernel():
    logits = logits_of((10, 256, 7), 1, 3.0)
    assert torch.equal(log_softmax(logits.bfloat16()), torch.log_softmax(logits.bfloat16(), dim=-1))
    assert torch.equal(log_softmax(logits[0, 0]), torch.log_softmax(logits[0, 0], dim=-1))
    with torch.autocast("cpu", dtype=torch.bfloat16):
        assert torch.equal(log_softmax(logits), torch.log_softmax(logits, dim=-1))


def test_log_prob_and_entropy_by_hand():
    logits = torch.tensor([[0.0, 0.0, 0.0, 0.0], [2.0, 0.0, 0.0, 0.0]])
    actions = torch.tensor([3, 0])
    z = 3.0 + torch.e ** 2
    expected = torch.tensor([-torch.log(torch.tensor(4.0)).item(), 2.0 - torch.log(torch.tensor(z)).item()])
    assert torch.allclose(log_prob(logits, actions), expected, atol=1e-6)
    p = torch.tensor([torch.e ** 2, 1.0, 1.0, 1.0]) / z
    assert torch.allclose(entropy(logits), torch.stack([torch.log(torch.tensor(4.0)), -(p * p.log()).sum()]), atol=1e-6)


CHECK = """
import torch
from igx.agents.sampling import log_softmax
for rows in (8, 16, 24, 48, 256, 2560):
    for seed in range(10):
        x = (torch.randn(3, rows, 7, generator=torch.Generator().manual_seed(seed)) * 5).requires_grad_()
        g = torch.randn(3, rows, 7, generator=torch.Generator().manual_seed(seed + 50))
        ours, theirs = log_softmax(x), torch.log_softmax(x, dim=-1)
        assert torch.equal(ours, theirs), (rows, seed)
        assert torch.equal(*(torch.autograd.grad(y, x, g)[0] for y in (ours, theirs))), (rows, seed)
print(torch.backends.cpu.get_cpu_capability())
"""


@pytest.mark.parametrize("capability", ["avx2", "default"])
def test_the_identity_holds_on_narrower_instruction_sets(capability):
    """torch picks its kernels by the CPU (ATEN_CPU_CAPABILITY caps it): AVX2's vectors hold 8
    rows, the scalar build's 1, so 16-row multiples are whole vectors on each."""
    env = {**os.environ, "ATEN_CPU_CAPABILITY": capability}
    done = subprocess.run([sys.executable, "-c", CHECK], env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().lower() == capability
