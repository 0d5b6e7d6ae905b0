"""`igx.bench.arithmetic`: the FLOPs an update does, counted, and the ceiling they put on frames/s.

The counts are checked against products computed by hand: a layer's forward and backward, and a
whole real PPO update on Late Explore with every row computed (no distinct-input pass), whose
products are exactly its acting rows, its last value pass and its minibatch epochs.
"""

import math

import pytest
import torch

from igx.bench.arithmetic import ceiling, count_update, custom_formulas, gemm_peak_gflops


def test_a_linear_layer_books_its_forward_and_both_gradients():
    layer = torch.nn.Linear(3, 4)
    x = torch.randn(5, 3, requires_grad=True)

    def step():
        layer(x).sum().backward()
        return 5

    counted = count_update(step)
    # forward 2*5*3*4 = 120; backward: the input's gradient 120 and the weight's 120
    assert counted["flops"] == 360 and counted["frames"] == 5
    assert counted["mflop_per_frame"] == pytest.approx(360 / 5 / 1e6)


def test_a_convolution_books_its_multiply_adds():
    conv = torch.nn.Conv2d(1, 2, 3)
    image = torch.randn(1, 1, 5, 5)

    def step():
        with torch.no_grad():
            conv(image)
        return 1

    # a 3x3 output of 2 channels, 9 multiply-adds each: 2 * 2 * 9 * 9
    assert count_update(step)["flops"] == 324


def test_onednns_packed_product_is_booked_by_its_shapes():
    from igx.agents.sequence_lstm import _packed_product, packed_products_available

    if not packed_products_available():  # not in this torch build: the LSTM takes plain products there
        pytest.skip("this torch has no oneDNN packed product")
    assert custom_formulas()
    weight, rows = torch.randn(8, 6), torch.randn(2, 6)
    packed = torch.ops.mkldnn._reorder_linear_weight(weight, 2)
    out = []
    counted = count_update(lambda: out.append(_packed_product(rows, packed)) or 1)
    torch.testing.assert_close(out[0], rows.mm(weight.t()))  # outside the count: only the packed product is in it
    assert counted["flops"] == 2 * 2 * 6 * 8 and set(counted["by_op"]) == {"_linear_pointwise"}


def test_the_sequence_lstm_books_the_same_products_packed_or_not():
    """The recurrent product packed by oneDNN is booked as the plain product it replaces: an LSTM
    over 4 steps of 3 sequences does the same arithmetic either way."""
    from igx.agents.sequence_lstm import lstm_sequence, packed_products_available

    # asked as the LSTM asks (by dtype), so that its cached probe does not run inside the count
    if not packed_products_available(torch.float32):
        pytest.skip("this torch has no oneDNN packed product")
    cell = torch.nn.LSTMCell(8, 8)
    encoded = torch.randn(4, 3, 8, requires_grad=True)

    def step(packed):
        features, _ = lstm_sequence(cell, encoded, torch.zeros(3, 16), torch.ones(4, 3, 1), packed=packed)
        features.sum().backward()
        return 12

    packed, plain = count_update(lambda: step(True)), count_update(lambda: step(False))
    assert packed["flops"] == plain["flops"] > 0 and "_linear_pointwise" in packed["by_op"]


def test_a_real_update_books_exactly_the_products_it_computes():
    """One PPO update of one seed on Late Explore, every row computed: 2,048 acting rows, the
    value of the 16 envs' last observations, and 4 epochs x 8 minibatches x 256 rows forward and
    backward (3 products a layer), through the Minigrid network's layers (the value head's one
    column computed as two: igx.agents.stacked.kernel_width)."""
    from igx.agents.group import GroupAnswer
    from igx.agents.optimise import StackedLearner
    from igx.bench.training import build_trainers, lockstep_update

    trainers = build_trainers("ppo", 1)
    try:
        StackedLearner.by_distinct_input = GroupAnswer.by_distinct_input = False
        counted = count_update(lambda: lockstep_update(trainers))
    finally:
        StackedLearner.by_distinct_input = GroupAnswer.by_distinct_input = True
    per_row = 2 * (144 * 256 + 256 * 256 + 256 * 256 + 256 * 7 + 256 * 256 + 256 * 2)
    assert counted["frames"] == 2048
    assert counted["flops"] == (2048 + 16 + 3 * 4 * 8 * 256) * per_row
    assert set(counted["by_op"]) == {"baddbmm", "bmm"}


def test_the_distinct_input_pass_books_less_than_every_row():
    """The same update with the distinct-input passes on (a worker's way): far fewer products, a
    positive count, so the bench's arithmetic is that of what a worker runs."""
    from igx.bench.training import build_trainers, lockstep_update

    trainers = build_trainers("ppo", 1)
    counted = count_update(lambda: lockstep_update(trainers))
    per_row = 2 * (144 * 256 + 256 * 256 + 256 * 256 + 256 * 7 + 256 * 256 + 256 * 2)
    assert 0 < counted["flops"] < (2048 + 16 + 3 * 4 * 8 * 256) * per_row / 2


def test_the_ceiling_follows_from_the_peak_and_the_env():
    # 100 MFLOP a frame at 50 GFLOP/s: 500 frames/s learning; an env of 500 steps/s on the same
    # core halves it; 100 frames/s measured do 10 GFLOP/s, a fifth of the peak
    c = ceiling(100.0, 50.0, 100.0, env_steps_per_s=500.0)
    assert c["ceiling_fps_learning"] == pytest.approx(500.0)
    assert c["ceiling_fps_with_env"] == pytest.approx(250.0)
    assert c["achieved_gflops"] == pytest.approx(10.0)
    assert c["share_of_peak"] == pytest.approx(0.2)
    assert "ceiling_fps_with_env" not in ceiling(100.0, 50.0, 100.0)


def test_the_core_peak_is_a_positive_rate():
    peak = gemm_peak_gflops(size=128, repeats=2)
    assert math.isfinite(peak) and peak > 0
