"""An LSTMCell run over R steps of a sequence batch, its weight gradients as one product each.

Run step by step under autograd, an `nn.LSTMCell` adds each step's weight gradients, two
(2048 x 512) outer products of a 4-sequence batch, into the weights' gradients: 128 products a
ViZDoom minibatch, each writing 4 MiB for K = 4 terms, two thirds of a ViZDoom update's time
(`igx bench --vizdoom`). The same function is computed here with
- the input projection x_t W_ih^T + b_ih + b_hh of every step in one product before the loop
  (its weight gradient then is one product over all steps, by autograd), and
- the recurrent product h_{t-1} W_hh^T in the loop with W_hh detached, so that autograd carries
  the gradients through h but adds nothing to W_hh per step; `_RecurrentWeightGradient` gives W_hh
  its gradient, sum_t g_t^T h_{t-1} with g_t the gates' gradient, as one product in backward.
The gate arithmetic is LSTMCell's (gates i, f, g, o); outputs and gradients agree with the
step-by-step cell to rounding (tests/agents/test_sequence_lstm.py).

The recurrent product is a 4-row product per step, which MKL's general product (torch's default
on a CPU) runs at a fraction of its speed: it repacks W_hh at every call. Where torch carries
oneDNN, W_hh and its transpose are packed once a sequence batch instead (oneDNN's prepacked linear,
the kernels torch's own compiler uses on CPUs) for the products forward and back: about a third
of the time a step (`lstm_sequence(packed=True)`; without oneDNN, the plain product a step).
"""

from __future__ import annotations

import functools

import torch
from torch import nn


class _Inputs:
    """The h_{t-1} the loop fed to the recurrent product, filled in by the loop, read in backward."""

    def __init__(self):
        self.rows: list[torch.Tensor] = []


class _RecurrentWeightGradient(torch.autograd.Function):
    """The identity on the gates' input projections; its backward, which receives the gates'
    gradient g (R*C, 4H), also returns W_hh's: g^T (h_{t-1} of every step)."""

    @staticmethod
    def forward(ctx, projected: torch.Tensor, weight_hh: torch.Tensor, inputs: _Inputs) -> torch.Tensor:
        ctx.inputs, ctx.weight_dtype = inputs, weight_hh.dtype
        return projected.view_as(projected)

    @staticmethod
    def backward(ctx, grad: torch.Tensor):
        previous = torch.cat(ctx.inputs.rows)  # (R*C, H), time-major as grad's rows
        # in W_hh's own dtype (fp32): under autocast the gates' gradient may be bf16
        weight_grad = grad.reshape(-1, grad.shape[-1]).t().to(ctx.weight_dtype).mm(previous.to(ctx.weight_dtype))
        return grad, weight_grad, None


def _packed_product(x: torch.Tensor, packed: torch.Tensor) -> torch.Tensor:
    """x W^T with W packed by oneDNN (`_reorder_linear_weight`)."""
    return torch.ops.mkldnn._linear_pointwise(x.contiguous(), packed, None, "none", [], "")


@functools.cache
def packed_products_available(dtype: torch.dtype = torch.float32) -> bool:
    """Whether this torch carries oneDNN's prepacked linear (its CPU builds for x86 do) for `dtype`
    and it gives the plain product on a small probe: a private operator, so it is tried, not
    assumed. Per dtype, because oneDNN's bf16 packing needs AVX-512 (BW, VL, DQ) or AVX-NE-CONVERT:
    on an AVX2-only CPU fp32 packs and bf16 (`--precision bf16`, emulated there) takes the plain
    product."""
    if not torch.backends.mkldnn.is_available():
        return False
    try:
        weight = torch.linspace(-1.0, 1.0, 48).reshape(8, 6).to(dtype)
        rows = torch.linspace(0.5, -0.5, 12).reshape(2, 6).to(dtype)
        packed = _packed_product(rows, torch.ops.mkldnn._reorder_linear_weight(weight, 2))
    except (AttributeError, RuntimeError, TypeError):
        return False
    rtol, atol = (1e-5, 1e-6) if dtype == torch.float32 else (2e-2, 2e-2)  # bf16 keeps 8 bits of mantissa
    return torch.allclose(packed.float(), rows.mm(weight.t()).float(), rtol=rtol, atol=atol)


class _PackedWeights:
    """W_hh (4H, H) packed for h_{t-1} W_hh^T, and its transpose for the gradient back to h."""

    def __init__(self, weight: torch.Tensor, rows: int, backward: bool):
        self.forward = torch.ops.mkldnn._reorder_linear_weight(weight, rows)
        self.backward = torch.ops.mkldnn._reorder_linear_weight(weight.t().contiguous(), rows) if backward else None


class _PackedRecurrentProduct(torch.autograd.Function):
    """h -> h W_hh^T with the packed weights; the gradient flows back to h only (W_hh's comes
    from `_RecurrentWeightGradient`)."""

    @staticmethod
    def forward(ctx, h: torch.Tensor, weights: _PackedWeights) -> torch.Tensor:
        ctx.weights = weights
        return _packed_product(h, weights.forward)

    @staticmethod
    def backward(ctx, grad: torch.Tensor):
        return _packed_product(grad.to(ctx.weights.backward.dtype), ctx.weights.backward), None


def recurrent_gates(weight_hh: torch.Tensor, rows: int, packed: bool):
    """The step's gates, (projected x_t, h_{t-1}) -> projected + h_{t-1} W_hh^T, W_hh detached
    (cast to autocast's dtype once where it is on): with `packed`, W_hh packed once for the whole
    sequence batch where oneDNN packs W_hh's dtype (`packed_products_available`), else one plain
    product a step."""
    weight = weight_hh.detach()
    if torch.is_autocast_enabled("cpu"):  # cast once: autocast would cast this non-leaf at every step
        weight = weight.to(torch.get_autocast_dtype("cpu"))
    if packed and packed_products_available(weight.dtype):
        weights = _PackedWeights(weight, rows, backward=torch.is_grad_enabled())
        return lambda projected, h: projected + _PackedRecurrentProduct.apply(h.to(weight.dtype), weights)
    recurrent = weight.t()
    return lambda projected, h: torch.addmm(projected, h, recurrent)


def lstm_sequence(cell: nn.LSTMCell, encoded: torch.Tensor, memory: torch.Tensor, keep: torch.Tensor,
                  packed: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
    """`cell` over R steps: encoded (R, C, in), memory (C, 2H) = [h, c] fed with step 0, keep
    (R, C, 1) zeroing the memory where a step (after the first) begins an episode; `packed`: the
    recurrent product with oneDNN's packed weights (`packed_products_available`). Returns the
    features h_t (R, C, H) and the memory after the last step."""
    steps, count = encoded.shape[:2]
    hidden = cell.hidden_size
    projected = torch.addmm(cell.bias_ih + cell.bias_hh, encoded.reshape(steps * count, -1), cell.weight_ih.t())
    fed = _Inputs()
    projected = _RecurrentWeightGradient.apply(projected, cell.weight_hh, fed).reshape(steps, count, -1)
    gates_of = recurrent_gates(cell.weight_hh, count, packed)
    h, c = memory[:, :hidden], memory[:, hidden:]
    features = []
    for j in range(steps):
        if j:
            h, c = h * keep[j], c * keep[j]
        fed.rows.append(h.detach())  # no grad_fn: a graph tensor held by the node would be a cycle, never freed
        gates = gates_of(projected[j], h)
        i, f, g, o = gates.chunk(4, dim=1)
        c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(g)
        h = torch.sigmoid(o) * torch.tanh(c)
        features.append(h)
    return torch.stack(features), torch.cat([h, c], dim=1)
