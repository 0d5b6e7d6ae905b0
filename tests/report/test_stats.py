"""The statistics against hand-computed values, and the bootstrap's properties."""

import numpy as np
import pytest

from igx.report.stats import Bootstrap, auc_per_run, final_per_run, final_window, improvement_interval
from igx.report.stats import iqm, mean_samples, optimality_gap, probability_of_improvement
from igx.report.stats import percentile_band, resampled_means, stratified_interval, stratified_resample


@pytest.mark.parametrize("points, window", [(1, 1), (5, 1), (10, 1), (11, 2), (20, 2), (128, 13)])
def test_final_window_is_max_one_ceil_tenth(points, window):
    assert final_window(points) == window


def test_final_and_auc_per_run():
    runs = np.array([[0.0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.0, 1.0, 1.0, 1.0, 0.5],   # 11 points: last 2
                     [1.0] * 11])
    assert final_per_run(runs) == pytest.approx([0.75, 1.0])
    assert auc_per_run(runs) == pytest.approx([7.5 / 11, 1.0])


def test_iqm_trims_a_quarter_from_each_end():
    assert iqm(np.array([8, 1, 7, 2, 6, 3, 5, 4])) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    assert iqm(np.array([0.0, 10.0, 1.0, 2.0, 100.0])) == pytest.approx(13 / 3)  # int(1.25)=1 cut each end
    assert iqm(np.array([[1.0, 2.0, 3.0, 4.0], [0.0, 0.0, 1.0, 9.0]])) == pytest.approx([2.5, 0.5])


def test_optimality_gap_counts_scores_above_gamma_as_gamma():
    assert optimality_gap(np.array([0.5, 1.2, 0.9, 1.0])) == pytest.approx((0.5 + 0 + 0.1 + 0) / 4)
    assert optimality_gap(np.array([0.5]), gamma=0.75) == pytest.approx(0.25)


def test_probability_of_improvement_is_mann_whitney_u_over_pairs():
    x, y = np.array([3.0, 5.0]), np.array([1.0, 3.0, 6.0])
    # pairs x > y: (3>1), (5>1), (5>3) = 3; ties (3 == 3) count half: U = 3.5 of 6 pairs
    assert probability_of_improvement(x, y) == pytest.approx(3.5 / 6)
    assert probability_of_improvement(y, x) == pytest.approx(2.5 / 6)
    batched = probability_of_improvement(np.array([[1.0], [2.0]]), np.array([[2.0], [1.0]]))
    assert batched == pytest.approx([0.0, 1.0])


def test_degenerate_sample_gives_a_zero_width_interval():
    bootstrap = Bootstrap(resamples=500, seed=3)
    samples = mean_samples(np.full(6, 0.42), bootstrap, "final", "x")
    interval = bootstrap.interval(0.42, samples)
    assert interval.low == pytest.approx(0.42) and interval.high == pytest.approx(0.42)
    tasks = [np.full(3, 0.5), np.full(4, 0.5)]
    assert stratified_interval(tasks, iqm, bootstrap, "iqm").low == pytest.approx(0.5)


def test_bootstrap_is_seeded_keyed_and_never_global():
    values = np.array([0.1, 0.4, 0.35, 0.8, 0.6, 0.2])
    np.random.seed(123)
    global_state = np.random.get_state()[1].copy()
    first = Bootstrap(resamples=1000, seed=7)
    a = first.interval(values.mean(), mean_samples(values, first, "final", "env", "algo"))
    b = first.interval(values.mean(), mean_samples(values, first, "final", "env", "algo"))
    other_seed = Bootstrap(resamples=1000, seed=8)
    c = other_seed.interval(values.mean(), mean_samples(values, other_seed, "final", "env", "algo"))
    d = first.interval(values.mean(), mean_samples(values, first, "final", "env", "other"))
    assert a == b  # same seed, same estimate: identical interval
    assert (a.low, a.high) != (c.low, c.high) and (a.low, a.high) != (d.low, d.high)
    assert a.low < values.mean() < a.high and (a.resamples, a.seed, a.level) == (1000, 7, 0.95)
    assert np.array_equal(np.random.get_state()[1], global_state)  # the global RNG was not touched


def test_resampled_means_equal_means_of_the_drawn_indices():
    values = np.arange(12.0).reshape(4, 3)
    means = resampled_means(values, np.random.Generator(np.random.PCG64(5)), 50)
    picks = np.random.Generator(np.random.PCG64(5)).integers(0, 4, size=(50, 4))
    assert means == pytest.approx(values[picks].mean(axis=1))


def test_stratified_resample_keeps_runs_within_their_task():
    tasks = [np.array([0.0, 0.1]), np.array([10.0, 11.0, 12.0])]
    draws = stratified_resample(tasks, np.random.Generator(np.random.PCG64(0)), 200)
    assert draws.shape == (200, 5)
    assert np.isin(draws[:, :2], tasks[0]).all() and np.isin(draws[:, 2:], tasks[1]).all()


def test_improvement_interval_averages_tasks():
    bootstrap = Bootstrap(resamples=300)
    certain = improvement_interval([np.array([0.9, 0.8])], [np.array([0.1, 0.2])], bootstrap, "k")
    assert (certain.estimate, certain.low, certain.high) == (1.0, 1.0, 1.0)
    mixed = improvement_interval([np.array([0.9, 0.8]), np.array([0.0])], [np.array([0.1]), np.array([0.5])],
                                 bootstrap, "k")
    assert mixed.estimate == pytest.approx(0.5)  # task 1: P = 1, task 2: P = 0


def test_percentile_band_matches_numpy_percentile():
    samples = np.random.Generator(np.random.PCG64(2)).normal(size=(2000, 7))
    low, high = percentile_band(samples, 0.95)
    assert low == pytest.approx(np.percentile(samples, 2.5, axis=0))
    assert high == pytest.approx(np.percentile(samples, 97.5, axis=0))
    small = np.arange(5.0)[:, None]
    assert percentile_band(small, 0.5)[0] == pytest.approx(np.percentile(small, 25, axis=0))
