"""Intervals that hold at the seed counts the paper uses (2 to 10 seeds a cell): Student t over
seeds with a small-sample skewness correction, a conservative Welch interval for differences, and
Holm-Bonferroni for claims made of several comparisons.

Why not the percentile bootstrap over seeds: with 3 seeds its interval is about the range of the
seeds and covers the true mean ~75% of the time where it claims 95% (`python -m
igx.report.coverage` measures it). The t interval pays for how little 3 seeds say about their
own spread.

A cell's mean over its runs (`mean_estimate`), n runs with one score each (final return, AUC or
success rate):
- se^2 = s^2 / n, s^2 the runs' sample variance (ddof=1), df = n - 1;
- se^2 is floored by mean(noise_var) / n, noise_var being each run's sampling variance of its score
  from its evaluation episodes (the mean over the score's points of return_std^2 / episodes,
  divided by the number of points): the scores vary at least that much, so runs that agree by
  chance do not give a zero-width interval while their evaluations were noisy;
- the interval is the set of truths m whose studentised distance T = (mean - m) / se has
  |g(T)| <= t_{(1+level)/2, df}, with Hall's (1992) transformation
  g(T) = T + kappa T^2 / 3 + kappa^2 T^3 / 27 + kappa / 6, kappa = cumulant3 / se^3 and
  cumulant3 = m3 / n^2 the third cumulant of the mean (m3 the runs' mean cubed deviation).
  kappa = 0 (symmetric runs) gives the plain t interval mean -/+ t se. Scores in [0, 1] are
  skewed near either end (Beta(2, 8) runs, or a quarter of the seeds at the ceiling): there the
  plain t interval of a cell covers ~0.92 at 5 seeds, mostly missing on the long tail's side;
  the correction widens that side and brings it to ~0.94-0.95.
A difference of two independent cells (`MeanEstimate.minus`): se = hypot(se1, se2); cumulant3 =
cumulant3_1 - cumulant3_2 (cumulants of independent terms add); df = `difference_df`, the harmonic
mean of Welch-Satterthwaite's df and the smaller df of a side with spread (Welch's df alone
covers ~0.92 at 3 seeds against 10). One run (or a side with one run): se = inf, the interval is
(-inf, inf) and the p-value 1.

`p_value(threshold)` is the test the interval inverts (p < 1 - level exactly when the threshold
lies outside the interval). A claim that rests on several comparisons decides each at the
family's level through Holm's step-down adjustment (`holm`), so the chance that any of its true
null hypotheses is rejected stays below alpha.

Coverage is measured in coverage.py and held to >= 0.93 by tests/report/test_coverage.py at 3, 5
and 10 seeds: normal, unequal spreads, uneven seed counts, near the ceiling, Beta, scores averaged
from noisy evaluation episodes, seeds that train alike. It cannot hold for every distribution: a
cell whose seeds either solve the task or fail outright is, at 3 seeds, often seen as 3 solves,
and no interval from those 3 numbers covers its true mean then (coverage.py prints that case; a
cell with a quarter of its seeds at the ceiling covers ~0.92 at 3 seeds for the same reason).

numpy and math only: the t distribution is computed in `t_distribution.py` (regularised
incomplete beta by its continued fraction; the quantile by safeguarded Halley steps from Hill's
approximation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from igx.report.stats import Interval
from igx.report.t_distribution import t_quantile, t_tail


def _skew_transform(statistic: float, kappa: float) -> float:
    """Hall's g: the studentised statistic T = (estimate - truth) / se mapped to a nearly
    symmetric one, g(T) = T + kappa T^2 / 3 + kappa^2 T^3 / 27 + kappa / 6 (increasing in T)."""
    return statistic + kappa * statistic ** 2 / 3.0 + kappa ** 2 * statistic ** 3 / 27.0 + kappa / 6.0


def _skew_inverse(value, kappa):
    """The T with g(T) = value (floats or numpy arrays). From g(T) = ((1 + kappa T / 3)^3 - 1) /
    kappa + kappa / 6: T = 3 (c - 1) / kappa with c = cbrt(1 + w), w = kappa (value - kappa / 6);
    written as 3 (value - kappa / 6) / (c^2 + c + 1), which does not cancel as kappa goes to 0."""
    root = np.cbrt(1.0 + kappa * (value - kappa / 6.0))
    return 3.0 * (value - kappa / 6.0) / (root * root + root + 1.0)


def _skewed_bounds(estimate, se, kappa, quantile):
    """(low, high): the truths whose T = (estimate - truth) / se has g(T) = +quantile, -quantile."""
    return estimate - _skew_inverse(quantile, kappa) * se, estimate - _skew_inverse(-quantile, kappa) * se


@dataclass(frozen=True)
class MeanEstimate:
    """A mean over runs (or a difference of two such means) with its standard error and degrees of freedom."""

    estimate: float
    se: float  # standard error of `estimate`; math.inf when it cannot be estimated (fewer than 2 runs)
    df: float  # degrees of freedom of its t distribution (math.inf allowed)
    runs: int  # runs behind it (for a difference: the smaller side)
    cumulant3: float = 0.0  # estimated third cumulant of `estimate` (its skewness x se^3); 0: plain t

    @property
    def kappa(self) -> float:
        """The standardised skewness of `estimate` (cumulant3 / se^3) that skews the interval."""
        if math.isinf(self.se) or self.se == 0.0:
            return 0.0
        return self.cumulant3 / self.se ** 3

    def bounds(self, level: float = 0.95) -> tuple[float, float]:
        """The values whose studentised distance T = (estimate - value) / se has
        g(T) = -/+ t_{(1+level)/2, df}: estimate -/+ t * se when cumulant3 is 0 (module
        docstring); (-inf, inf) when se is inf."""
        _check_level(level)
        if math.isinf(self.se):
            return -math.inf, math.inf
        if self.se == 0.0:
            return self.estimate, self.estimate
        low, high = _skewed_bounds(self.estimate, self.se, self.kappa, t_quantile(0.5 * (1.0 + level), self.df))
        return float(low), float(high)

    def p_value(self, threshold: float = 0.0) -> float:
        """Two-sided p-value of H0 "the true value is `threshold`" (the same test as `bounds`:
        p < 1 - level exactly when the threshold lies outside the interval)."""
        if math.isinf(self.se):
            return 1.0
        if self.se == 0.0:
            return 0.0 if self.estimate != threshold else 1.0
        statistic = _skew_transform((self.estimate - threshold) / self.se, self.kappa)
        return min(1.0, 2.0 * t_tail(abs(statistic), self.df))

    def minus(self, other: MeanEstimate) -> MeanEstimate:
        """self - other for independent estimates: Welch's se, `difference_df` degrees of freedom;
        the third cumulants of independent estimates subtract like their means."""
        runs = min(self.runs, other.runs)
        estimate = self.estimate - other.estimate
        if math.isinf(self.se) or math.isinf(other.se):
            return MeanEstimate(estimate, math.inf, 0.0, runs)
        return MeanEstimate(estimate, math.hypot(self.se, other.se), difference_df(self, other), runs,
                            self.cumulant3 - other.cumulant3)

    def interval(self, level: float = 0.95) -> Interval:
        """For the tables: the interval of `bounds` as an Interval (no resamples, no seed)."""
        low, high = self.bounds(level)
        return Interval(self.estimate, low, high, level, resamples=0, seed=0)


def welch_df(first: MeanEstimate, second: MeanEstimate) -> float:
    """Welch-Satterthwaite: (v1 + v2)^2 / (v1^2/df1 + v2^2/df2) with v = se^2 (finite se)."""
    v1, v2 = first.se ** 2, second.se ** 2
    if v1 + v2 == 0.0:  # no spread on either side: the interval has zero width whatever the df
        return first.df + second.df
    spread = sum(v * v / df for v, df in ((v1, first.df), (v2, second.df)) if v > 0.0)
    return math.inf if spread == 0.0 else (v1 + v2) ** 2 / spread


def difference_df(first: MeanEstimate, second: MeanEstimate) -> float:
    """The df of a difference: the harmonic mean of Welch-Satterthwaite's and the smaller df of a
    side with spread, 2 / (1 / welch + 1 / smaller).

    Welch's df is itself estimated from the two sample variances, and it comes out too large
    exactly when the noisier side's variance came out too small: at 3 seeds against 10 its
    interval covers 0.92 (coverage.py, "uneven"). The smaller side's df alone (Hsu's bound) is
    safe but ~35% wider at 3 seeds a side when the spreads are equal; the harmonic mean covers
    >= 0.945 in every scenario of coverage.py from 3 seeds up, at +16% width against Welch's df
    for 3 against 3 seeds with equal spreads and +3% at 10 against 10.
    """
    welch = welch_df(first, second)
    sides = [side.df for side in (first, second) if side.se > 0.0]
    smaller = min(sides) if sides else welch
    if math.isinf(welch) and math.isinf(smaller):
        return math.inf
    return 2.0 / (1.0 / welch + 1.0 / smaller)


def _check_level(level: float) -> None:
    if not 0.0 < level < 1.0:
        raise ValueError(f"a confidence level is in (0, 1), got {level}")


def _cell_moments(scores: np.ndarray, noise_var: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per row of `scores` (cells, runs >= 2): its mean, se^2 (between-run variance, floored by
    the mean episode-noise variance, over runs) and third cumulant of the mean (m3 / runs^2)."""
    runs = scores.shape[-1]
    if not np.isfinite(scores).all():
        raise ValueError(f"run scores must be finite, got {scores.tolist()}")
    estimate = scores.mean(axis=-1)
    deviations = scores - estimate[..., None]
    variance = (deviations * deviations).sum(axis=-1) / (runs - 1)
    if noise_var is not None:
        noise = np.asarray(noise_var, dtype=float)
        if noise.shape != scores.shape or not (np.isfinite(noise).all() and (noise >= 0).all()):
            raise ValueError(f"noise_var must be one finite variance >= 0 per run, got {noise.tolist()}")
        variance = np.maximum(variance, noise.mean(axis=-1))
    third_moment = (deviations * deviations * deviations).mean(axis=-1)
    return estimate, variance / runs, third_moment / runs ** 2


def mean_estimate(per_run: np.ndarray, noise_var: np.ndarray | None = None) -> MeanEstimate:
    """The mean of each run's score with its standard error, df and third cumulant (module docstring).

    per_run: each run's score. noise_var: each run's sampling variance of that score from its
    evaluation episodes (computed by the caller), or None to use the runs' spread alone.
    """
    scores = np.asarray(per_run, dtype=float).ravel()
    if scores.size == 0:
        raise ValueError("a mean over no runs")
    noise = None if noise_var is None else np.asarray(noise_var, dtype=float).ravel()[None, :]
    return mean_estimates(scores[None, :], noise)[0]


def mean_estimates(per_run: np.ndarray, noise_var: np.ndarray | None = None) -> list[MeanEstimate]:
    """`mean_estimate` of every row of `per_run` (cells, runs) and of `noise_var` (same shape)."""
    scores = np.atleast_2d(np.asarray(per_run, dtype=float))
    cells, runs = scores.shape
    if runs < 2:
        if not np.isfinite(scores).all():
            raise ValueError(f"run scores must be finite, got {scores.tolist()}")
        return [MeanEstimate(float(row[0]), math.inf, 0.0, runs) for row in scores] if runs else []
    noise = None if noise_var is None else np.atleast_2d(np.asarray(noise_var, dtype=float))
    estimate, se_squared, cumulant3 = _cell_moments(scores, noise)
    df = float(runs - 1)
    return [MeanEstimate(float(mean), math.sqrt(float(square)), df, runs, float(third))
            for mean, square, third in zip(estimate, se_squared, cumulant3)]


def cell_bounds(per_run: np.ndarray, noise_var: np.ndarray | None = None,
                level: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
    """`mean_estimate(row, noise_row).bounds(level)` for every row of `per_run` (cells, runs) at
    once, as two arrays (low, high): the same interval, computed by the same code, for many cells
    with one number of runs (the points of a curve, the trials of a simulation)."""
    _check_level(level)
    scores = np.atleast_2d(np.asarray(per_run, dtype=float))
    cells, runs = scores.shape
    if runs < 2:
        return np.full(cells, -math.inf), np.full(cells, math.inf)
    noise = None if noise_var is None else np.atleast_2d(np.asarray(noise_var, dtype=float))
    estimate, se_squared, cumulant3 = _cell_moments(scores, noise)
    se = np.sqrt(se_squared)
    spread = se > 0.0
    kappa = np.divide(cumulant3, se ** 3, out=np.zeros(cells), where=spread)
    low, high = _skewed_bounds(estimate, se, kappa, t_quantile(0.5 * (1.0 + level), runs - 1))
    return np.where(spread, low, estimate), np.where(spread, high, estimate)


def holm(p_values: list[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values (step-down, made monotone, capped at 1), in input order.

    A comparison of a family is decided at level alpha when its adjusted p < alpha; the chance
    that any true null of the family is rejected is then at most alpha.
    """
    values = [float(p) for p in p_values]
    if any(not 0.0 <= p <= 1.0 for p in values):  # also refuses NaN
        raise ValueError(f"p-values are in [0, 1], got {values}")
    order = sorted(range(len(values)), key=values.__getitem__)
    adjusted = [0.0] * len(values)
    running = 0.0
    for rank, index in enumerate(order):
        running = max(running, min(1.0, (len(values) - rank) * values[index]))
        adjusted[index] = running
    return adjusted
