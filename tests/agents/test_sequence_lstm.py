"""The sequence LSTM (igx.agents.sequence_lstm) against nn.LSTMCell stepped by hand.

Same function and same gradients, to rounding: features and final memory; the gradients of both
weights and both biases, of the inputs and of the first memory; with episodes beginning inside
the sequences (the memory zeroed there), as ViZDoom's sequence batches have them.
"""

from __future__ import annotations

import functools
import platform

import pytest
import torch
from torch import nn

from igx.agents.sequence_lstm import lstm_sequence, packed_products_available

# the recurrent product plain (MKL's, a step) and with oneDNN's packed weights, where torch has them
PRODUCTS = pytest.mark.parametrize("packed", [False, pytest.param(True, marks=pytest.mark.skipif(
    not packed_products_available(), reason="this torch has no oneDNN prepacked linear"))])


def by_hand(cell: nn.LSTMCell, encoded, memory, keep):
    h, c = memory[:, :cell.hidden_size], memory[:, cell.hidden_size:]
    features = []
    for j in range(encoded.shape[0]):
        if j:
            h, c = h * keep[j], c * keep[j]
        h, c = cell(encoded[j], (h, c))
        features.append(h)
    return torch.stack(features), torch.cat([h, c], dim=1)


def outputs_and_gradients(run, cell, encoded, memory, keep, weights):
    features, last = run(cell, encoded, memory, keep)
    loss = (features * weights).sum() + last.square().sum()
    tensors = [cell.weight_ih, cell.weight_hh, cell.bias_ih, cell.bias_hh, encoded, memory]
    return features, last, torch.autograd.grad(loss, tensors)


@PRODUCTS
def test_the_sequence_lstm_is_the_cell_stepped_by_hand_with_resets(packed):
    generator = torch.Generator().manual_seed(0)
    steps, count, width, hidden = 12, 3, 10, 8
    cell = nn.LSTMCell(width, hidden)
    encoded = torch.randn(steps, count, width, generator=generator, requires_grad=True)
    memory = torch.randn(count, 2 * hidden, generator=generator, requires_grad=True)
    keep = torch.ones(steps, count, 1)
    keep[4, 0] = keep[7, 2] = keep[8, 2] = 0.0  # episodes begin there: the memory is zeroed
    weights = torch.randn(steps, count, hidden, generator=generator)
    mine = outputs_and_gradients(functools.partial(lstm_sequence, packed=packed), cell, encoded, memory, keep, weights)
    reference = outputs_and_gradients(by_hand, cell, encoded, memory, keep, weights)
    torch.testing.assert_close(mine[0], reference[0])
    torch.testing.assert_close(mine[1], reference[1])
    for name, a, b in zip(("weight_ih", "weight_hh", "bias_ih", "bias_hh", "inputs", "memory"), mine[2], reference[2]):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6, msg=name)
    assert mine[2][1].abs().sum() > 0  # W_hh does get a gradient (the one the custom backward gives)


@PRODUCTS
def test_a_reset_cuts_the_gradient_to_the_earlier_steps(packed):
    """Where every sequence begins an episode at step 5, no gradient of the later features
    reaches the inputs of steps 0-4: the zeroing is in the graph."""
    generator = torch.Generator().manual_seed(1)
    cell = nn.LSTMCell(6, 4)
    encoded = torch.randn(10, 2, 6, generator=generator, requires_grad=True)
    keep = torch.ones(10, 2, 1)
    keep[5] = 0.0
    features, _ = lstm_sequence(cell, encoded, torch.zeros(2, 8), keep, packed=packed)
    (grad,) = torch.autograd.grad(features[5:].sum(), [encoded])
    assert torch.all(grad[:5] == 0) and grad[5:].abs().sum() > 0


@PRODUCTS
def test_nothing_outlives_a_minibatch(monkeypatch, packed):
    """The backward's record of the fed memories dies with the graph: holding graph tensors there
    made a cycle through autograd that Python cannot collect (a ViZDoom worker grew ~100 MiB an
    update)."""
    import gc
    import weakref

    from igx.agents import sequence_lstm

    records = []

    class Recorded(sequence_lstm._Inputs):
        def __init__(self):
            super().__init__()
            records.append(weakref.ref(self))

    monkeypatch.setattr(sequence_lstm, "_Inputs", Recorded)
    cell = nn.LSTMCell(6, 4)
    for _ in range(3):
        encoded = torch.randn(5, 2, 6, requires_grad=True)
        features, last = lstm_sequence(cell, encoded, torch.zeros(2, 8), torch.ones(5, 2, 1), packed=packed)
        (features.sum() + last.sum()).backward()
        del features, last, encoded
    gc.collect()
    assert len(records) == 3 and all(record() is None for record in records)


def test_the_packed_product_runs_where_torch_has_it():
    """On x86 builds of torch (this project's CI) the packed recurrent product is what ViZDoom's
    updates run: the switch follows the probe, and a bf16 product under autocast stays close."""
    from igx.agents.recurrent import RecurrentActorCritic

    assert RecurrentActorCritic.packed_recurrence == packed_products_available()
    if platform.machine().lower() in ("x86_64", "amd64") and torch.backends.mkldnn.is_available():
        assert packed_products_available()  # the lever did not turn itself off unnoticed
    generator = torch.Generator().manual_seed(2)
    cell = nn.LSTMCell(16, 8)
    encoded = torch.randn(6, 2, 16, generator=generator)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        plain, _ = lstm_sequence(cell, encoded, torch.zeros(2, 16), torch.ones(6, 2, 1))
        packed, _ = lstm_sequence(cell, encoded, torch.zeros(2, 16), torch.ones(6, 2, 1), packed=True)
    torch.testing.assert_close(packed.float(), plain.float(), atol=0.02, rtol=0.02)


def onednn_packs_bf16(flags: set[str]) -> bool:
    """oneDNN's bf16 weight packing needs AVX-512 (BW, VL, DQ) or AVX-NE-CONVERT (torch's message)."""
    return {"avx512bw", "avx512vl", "avx512dq"} <= flags or "avx_ne_convert" in flags


@pytest.mark.skipif(platform.machine().lower() not in ("x86_64", "amd64") or not torch.backends.mkldnn.is_available(),
                    reason="oneDNN's packed linear is probed on x86 builds of torch")
def test_bf16_packs_where_onednn_can_and_trains_with_the_plain_product_elsewhere():
    """The probe answers per dtype, as the CPU allows: on an AVX2-only CPU oneDNN packs fp32 but
    refuses bf16, and a bf16 sequence (`--precision bf16`, emulated there) once died in
    `mkldnn_reorder_linear_weight`; it now takes the plain product, forward and back."""
    from igx.cpu import cpu_flags

    assert packed_products_available(torch.float32)
    assert packed_products_available(torch.bfloat16) == onednn_packs_bf16(cpu_flags())
    cell = nn.LSTMCell(16, 8)
    encoded = torch.randn(6, 2, 16, generator=torch.Generator().manual_seed(3), requires_grad=True)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        features, last = lstm_sequence(cell, encoded, torch.zeros(2, 16), torch.ones(6, 2, 1), packed=True)
    (features.float().sum() + last.float().sum()).backward()
    assert all(torch.isfinite(t).all() for t in (encoded.grad, cell.weight_hh.grad, cell.weight_ih.grad))


def test_the_packed_switch_packs_only_the_dtypes_the_probe_accepts(monkeypatch):
    """Where the probe refuses a dtype, `packed=True` never packs it (packing would raise); fp32,
    accepted, still packs: the dispatch is per dtype, whatever this CPU is."""
    from igx.agents import sequence_lstm

    class Packing(Exception):
        pass

    def refuse(*_args, **_kwargs):
        raise Packing

    monkeypatch.setattr(sequence_lstm, "packed_products_available", lambda dtype=torch.float32: dtype == torch.float32)
    monkeypatch.setattr(sequence_lstm, "_PackedWeights", refuse)
    cell = nn.LSTMCell(16, 8)
    encoded, memory, keep = torch.randn(4, 2, 16), torch.zeros(2, 16), torch.ones(4, 2, 1)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        features, _ = lstm_sequence(cell, encoded, memory, keep, packed=True)
    assert features.shape == (4, 2, 8)
    with pytest.raises(Packing):
        lstm_sequence(cell, encoded, memory, keep, packed=True)
