"""The sequence LSTM (igx.agents.sequence_lstm) against nn.LSTMCell stepped by hand.

Same function and same gradients, to rounding: features and final memory; the gradients of both
weights and both biases, of the inputs and of the first memory; with episodes beginning inside
the sequences (the memory zeroed there), as ViZDoom's sequence batches have them.
"""

from __future__ import annotations

import torch
from torch import nn

from igx.agents.sequence_lstm import lstm_sequence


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


def test_the_sequence_lstm_is_the_cell_stepped_by_hand_with_resets():
    generator = torch.Generator().manual_seed(0)
    steps, count, width, hidden = 12, 3, 10, 8
    cell = nn.LSTMCell(width, hidden)
    encoded = torch.randn(steps, count, width, generator=generator, requires_grad=True)
    memory = torch.randn(count, 2 * hidden, generator=generator, requires_grad=True)
    keep = torch.ones(steps, count, 1)
    keep[4, 0] = keep[7, 2] = keep[8, 2] = 0.0  # episodes begin there: the memory is zeroed
    weights = torch.randn(steps, count, hidden, generator=generator)
    mine = outputs_and_gradients(lstm_sequence, cell, encoded, memory, keep, weights)
    reference = outputs_and_gradients(by_hand, cell, encoded, memory, keep, weights)
    torch.testing.assert_close(mine[0], reference[0])
    torch.testing.assert_close(mine[1], reference[1])
    for name, a, b in zip(("weight_ih", "weight_hh", "bias_ih", "bias_hh", "inputs", "memory"), mine[2], reference[2]):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6, msg=name)
    assert mine[2][1].abs().sum() > 0  # W_hh does get a gradient (the one the custom backward gives)


def test_a_reset_cuts_the_gradient_to_the_earlier_steps():
    """Where every sequence begins an episode at step 5, no gradient of the later features
    reaches the inputs of steps 0-4: the zeroing is in the graph."""
    generator = torch.Generator().manual_seed(1)
    cell = nn.LSTMCell(6, 4)
    encoded = torch.randn(10, 2, 6, generator=generator, requires_grad=True)
    keep = torch.ones(10, 2, 1)
    keep[5] = 0.0
    features, _ = lstm_sequence(cell, encoded, torch.zeros(2, 8), keep)
    (grad,) = torch.autograd.grad(features[5:].sum(), [encoded])
    assert torch.all(grad[:5] == 0) and grad[5:].abs().sum() > 0


def test_nothing_outlives_a_minibatch(monkeypatch):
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
        features, last = lstm_sequence(cell, encoded, torch.zeros(2, 8), torch.ones(5, 2, 1))
        (features.sum() + last.sum()).backward()
        del features, last, encoded
    gc.collect()
    assert len(records) == 3 and all(record() is None for record in records)
