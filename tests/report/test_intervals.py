"""The t distribution, the mean and difference estimates and Holm's adjustment, against
published tables, closed forms and hand-computed values."""

import math

import numpy as np
import pytest

from igx.report.intervals import MeanEstimate, cell_bounds, difference_df, holm, mean_estimate, welch_df
from igx.report.stats import Interval
from igx.report.t_distribution import t_cdf, t_quantile


@pytest.mark.parametrize("p, df, table", [
    (0.975, 1, 12.7062047), (0.975, 2, 4.30265273), (0.975, 4, 2.77644511), (0.975, 9, 2.26215716),
    (0.975, 30, 2.04227246), (0.975, math.inf, 1.95996398), (0.995, 2, 9.92484320)])
def test_t_quantile_matches_the_tables(p, df, table):
    assert t_quantile(p, df) == pytest.approx(table, abs=1e-7)
    assert t_quantile(1.0 - p, df) == pytest.approx(-table, abs=1e-7)


@pytest.mark.parametrize("x", [-30.0, -2.5, -0.3, 0.0, 0.7, 4.3, 1e3])
def test_t_cdf_matches_the_closed_forms_of_one_two_and_infinite_df(x):
    assert t_cdf(x, 1) == pytest.approx(0.5 + math.atan(x) / math.pi, rel=1e-12, abs=1e-15)  # Cauchy
    assert t_cdf(x, 2) == pytest.approx(0.5 + x / (2.0 * math.sqrt(2.0 + x * x)), rel=1e-12, abs=1e-15)
    assert t_cdf(x, math.inf) == pytest.approx(0.5 * math.erfc(-x / math.sqrt(2.0)), rel=1e-14, abs=1e-300)


@pytest.mark.parametrize("df", [0.6, 2.7, 7.3, 41.9, 25000.5])
def test_t_cdf_is_symmetric_and_inverts_t_quantile_at_non_integer_df(df):
    for x in (0.1, 1.0, 2.2, 6.0):
        assert t_cdf(-x, df) == pytest.approx(1.0 - t_cdf(x, df), abs=1e-14)
    assert t_cdf(0.0, df) == 0.5
    for p in (1e-7, 0.01, 0.3, 0.5, 0.8, 0.975, 1.0 - 1e-6):
        x = t_quantile(p, df)
        assert t_cdf(x, df) == pytest.approx(p, rel=1e-10)
    # larger df, thinner tails: between the integer df around it
    assert t_quantile(0.975, math.floor(df) + 1) < t_quantile(0.975, df)
    if df > 1:
        assert t_quantile(0.975, df) < t_quantile(0.975, math.floor(df))


def test_t_cdf_far_out_in_the_tails():
    for df in (0.3, 1, 2.5, 1e8, math.inf):
        assert (t_cdf(math.inf, df), t_cdf(-math.inf, df)) == (1.0, 0.0)
    assert t_cdf(-1e200, 1) == pytest.approx(1.0 / (math.pi * 1e200), rel=1e-12)  # Cauchy: 1 / (pi |x|)
    assert t_cdf(-1e100, 2) == pytest.approx(0.5e-200, rel=1e-12)  # df 2: 1 / (2 x^2)


def test_t_functions_refuse_what_has_no_value():
    for bad_df in (0.0, -1.0, math.nan):
        with pytest.raises(ValueError):
            t_cdf(1.0, bad_df)
        with pytest.raises(ValueError):
            t_quantile(0.9, bad_df)
    for bad_p in (0.0, 1.0, -0.1, math.nan):
        with pytest.raises(ValueError):
            t_quantile(bad_p, 3)


def hall_bounds(estimate, se, cumulant3, quantile):
    """The skew-corrected bounds by the textbook form T = 3 (cbrt(1 + k (v - k/6)) - 1) / k."""
    kappa = cumulant3 / se ** 3
    inverse = [3.0 * (math.cbrt(1.0 + kappa * (v - kappa / 6.0)) - 1.0) / kappa for v in (quantile, -quantile)]
    return estimate - inverse[0] * se, estimate - inverse[1] * se


def test_mean_estimate_of_a_hand_computed_sample():
    found = mean_estimate(np.array([0.2, 0.4, 0.9]))
    # mean 0.5; deviations -0.3, -0.1, 0.4: s^2 = 0.26 / 2 = 0.13; third moment 0.036 / 3 = 0.012
    assert found.estimate == pytest.approx(0.5)
    assert found.se == pytest.approx(math.sqrt(0.13 / 3))
    assert (found.df, found.runs) == (2.0, 3)
    assert found.cumulant3 == pytest.approx(0.012 / 9)
    low, high = found.bounds()
    expected = hall_bounds(0.5, math.sqrt(0.13 / 3), 0.012 / 9, 4.30265273)
    assert (low, high) == pytest.approx(expected, abs=1e-7)
    # right-skewed runs: the interval reaches further above the mean than below it
    assert high - 0.5 > 0.5 - low > 0.0
    assert 0.5 - 4.30265273 * found.se < low


def test_a_symmetric_sample_gets_the_plain_t_interval():
    found = mean_estimate([0.2, 0.4, 0.6])
    assert found.cumulant3 == pytest.approx(0.0, abs=1e-18)
    half = 4.30265273 * math.sqrt(0.04 / 3)
    assert found.bounds() == pytest.approx((0.4 - half, 0.4 + half), abs=1e-7)
    interval = found.interval()
    assert isinstance(interval, Interval)
    assert (interval.estimate, interval.level, interval.resamples, interval.seed) == (pytest.approx(0.4), 0.95, 0, 0)
    assert (interval.low, interval.high) == pytest.approx(found.bounds())
    low90, high90 = found.bounds(0.9)
    assert interval.low < low90 < high90 < interval.high


def test_episode_noise_floors_the_spread_of_runs_that_agree():
    agreeing = mean_estimate([0.5, 0.5, 0.5], noise_var=[0.03, 0.01, 0.02])
    assert agreeing.se == pytest.approx(math.sqrt(0.02 / 3))
    assert agreeing.bounds() == pytest.approx((0.5 - 4.30265273 * math.sqrt(0.02 / 3),
                                               0.5 + 4.30265273 * math.sqrt(0.02 / 3)), abs=1e-7)
    assert mean_estimate([0.5, 0.5, 0.5]).bounds() == (0.5, 0.5)  # no noise given: nothing to floor by
    spread = mean_estimate([0.2, 0.4, 0.9], noise_var=[0.001, 0.001, 0.001])  # noise below the spread
    assert spread.se == pytest.approx(math.sqrt(0.13 / 3))
    with pytest.raises(ValueError):
        mean_estimate([0.2, 0.4], noise_var=[0.1])
    with pytest.raises(ValueError):
        mean_estimate([0.2, 0.4], noise_var=[0.1, -0.1])


def test_one_run_has_no_interval():
    single = mean_estimate([0.7])
    assert (single.estimate, single.se, single.runs) == (0.7, math.inf, 1)
    assert single.bounds() == (-math.inf, math.inf)
    assert single.p_value(0.0) == 1.0
    difference = mean_estimate([0.2, 0.4, 0.9]).minus(single)
    assert difference.estimate == pytest.approx(-0.2)
    assert difference.bounds() == (-math.inf, math.inf) and difference.p_value() == 1.0
    assert difference.runs == 1
    with pytest.raises(ValueError):
        mean_estimate([])


def test_difference_by_hand():
    first = MeanEstimate(0.6, 0.1, 2.0, 3, cumulant3=0.001)
    second = MeanEstimate(0.4, 0.2, 4.0, 5, cumulant3=0.0005)
    # Welch-Satterthwaite: (0.01 + 0.04)^2 / (0.01^2 / 2 + 0.04^2 / 4) = 0.0025 / 0.00045 = 5.56
    welch = 0.0025 / 0.00045
    assert welch_df(first, second) == pytest.approx(welch)
    difference = first.minus(second)
    assert difference.estimate == pytest.approx(0.2)
    assert difference.se == pytest.approx(math.sqrt(0.05))
    # the df used: harmonic mean of Welch's 5.56 and the smaller side's 2
    assert difference.df == pytest.approx(2.0 / (1.0 / welch + 1.0 / 2.0))
    assert difference_df(first, second) == difference.df
    assert difference.runs == 3
    assert difference.cumulant3 == pytest.approx(0.0005)
    symmetric = MeanEstimate(0.6, 0.1, 2.0, 3).minus(MeanEstimate(0.4, 0.2, 4.0, 5))
    half = t_quantile(0.975, 2.0 / (1.0 / welch + 0.5)) * math.sqrt(0.05)
    assert symmetric.bounds() == pytest.approx((0.2 - half, 0.2 + half))
    # a side without spread adds nothing: the other side's df, Welch's and the smaller alike
    assert MeanEstimate(0.6, 0.0, 2.0, 3).minus(MeanEstimate(0.4, 0.2, 4.0, 5)).df == pytest.approx(4.0)
    assert MeanEstimate(0.6, 0.1, math.inf, 3).minus(MeanEstimate(0.4, 0.1, math.inf, 5)).df == math.inf


@pytest.mark.parametrize("runs", [[0.2, 0.4, 0.9], [0.2, 0.4, 0.6], [0.91, 0.97, 1.0, 1.0, 0.62]])
def test_p_value_is_the_test_the_interval_inverts(runs):
    found = mean_estimate(runs)
    low, high = found.bounds(0.95)
    assert found.p_value(low) == pytest.approx(0.05, rel=1e-9)
    assert found.p_value(high) == pytest.approx(0.05, rel=1e-9)
    assert found.p_value(low - 0.01) < 0.05 < found.p_value(low + 0.01)
    assert found.p_value(high + 0.01) < 0.05 < found.p_value(high - 0.01)


def test_p_value_without_spread():
    exact = MeanEstimate(0.3, 0.0, 2.0, 3)
    assert exact.p_value(0.0) == 0.0 and exact.p_value(0.3) == 1.0
    assert exact.bounds() == (0.3, 0.3)
    # plain t: t = 0.3 / 0.1 = 3 on 2 df -> 2 (1 - F(3)) = 1 - 3 / sqrt(11)
    assert MeanEstimate(0.3, 0.1, 2.0, 3).p_value(0.0) == pytest.approx(1.0 - 3.0 / math.sqrt(11.0))


def test_holm_by_hand():
    # sorted 0.005, 0.01, 0.03, 0.04 times 4, 3, 2, 1 = 0.02, 0.03, 0.06, 0.04 -> monotone 0.06
    assert holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert holm([0.5, 0.6]) == [1.0, 1.0]
    assert holm([0.01, 0.01]) == pytest.approx([0.02, 0.02])
    assert holm([0.2]) == [0.2]
    assert holm([]) == []
    with pytest.raises(ValueError):
        holm([0.1, math.nan])


def test_cell_bounds_are_mean_estimate_bounds_row_by_row():
    rng = np.random.default_rng(4)
    scores = rng.beta(2.0, 5.0, size=(200, 4))
    scores[0] = 0.5  # no spread: zero width without noise, the noise floor with it
    noise = rng.uniform(0.0, 0.01, size=(200, 4))
    for noise_var in (None, noise):
        low, high = cell_bounds(scores, noise_var, level=0.9)
        for row in range(200):
            row_noise = None if noise_var is None else noise_var[row]
            expected = mean_estimate(scores[row], row_noise).bounds(0.9)
            assert (low[row], high[row]) == pytest.approx(expected, rel=1e-12, abs=1e-15)
    assert cell_bounds(scores, None)[0][0] == cell_bounds(scores, None)[1][0] == 0.5
    low, high = cell_bounds(scores[:, :1])
    assert np.all(low == -math.inf) and np.all(high == math.inf)
