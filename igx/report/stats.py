"""The statistics of `igx compare`: per-run scores, rliable's aggregates, stratified bootstrap CIs.

Aggregates follow Agarwal et al. (NeurIPS 2021, the `rliable` package): interquartile mean (25%
trimmed mean over runs x tasks), optimality gap, probability of improvement (Mann-Whitney U /
(n_x n_y), averaged over tasks), each with a percentile interval from a *stratified* bootstrap
(runs resampled with replacement within each task). Implemented here with numpy because rliable
draws from the global `np.random` (and pulls in arch and statsmodels): every resample below comes
from a `numpy.random.Generator` derived from (bootstrap seed, what is being estimated), so an
interval does not change when other rows are added to or filtered out of a comparison.

All resamples are drawn at once as an index array (resamples x runs) and applied with fancy
indexing; means over resampled runs are a (resamples x runs) count matrix times the data.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

DEFAULT_RESAMPLES = 2000
DEFAULT_LEVEL = 0.95
FINAL_SHARE = 0.1  # "final" = the last 10% of the evaluation points


def final_window(points: int) -> int:
    """How many trailing points make a run's final score: max(1, ceil(0.1 n)) (docs/decisions.md
    "A run's final score")."""
    return max(1, math.ceil(FINAL_SHARE * points))


def final_per_run(matrix: np.ndarray) -> np.ndarray:
    """Each row's mean over its last max(1, ceil(0.1 n)) columns; rows are runs, columns points."""
    matrix = np.asarray(matrix, dtype=float)
    return matrix[:, -final_window(matrix.shape[1]):].mean(axis=1)


def auc_per_run(matrix: np.ndarray) -> np.ndarray:
    """Each row's mean over all its points: the area under the curve normalised by its length."""
    return np.asarray(matrix, dtype=float).mean(axis=1)


def iqm(scores: np.ndarray, axis: int = -1) -> np.ndarray:
    """Interquartile mean: drop int(0.25 n) lowest and highest along `axis`, average the rest
    (scipy's trim_mean(x, 0.25), which rliable uses)."""
    ordered = np.sort(np.asarray(scores, dtype=float), axis=axis)
    count = ordered.shape[axis]
    cut = int(0.25 * count)
    kept = np.take(ordered, np.arange(cut, count - cut), axis=axis)
    return kept.mean(axis=axis)


def optimality_gap(scores: np.ndarray, gamma: float = 1.0, axis: int = -1) -> np.ndarray:
    """How far below `gamma` the scores fall on average; scores above gamma count as gamma."""
    return gamma - np.minimum(np.asarray(scores, dtype=float), gamma).mean(axis=axis)


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) on one task: the Mann-Whitney U of x over y divided by n_x n_y (ties count half).

    Vectorised over leading axes: x (..., n_x) and y (..., n_y) give an array of shape (...).
    """
    x = np.asarray(x, dtype=float)[..., :, None]
    y = np.asarray(y, dtype=float)[..., None, :]
    wins = (x > y).mean(axis=(-2, -1))
    ties = (x == y).mean(axis=(-2, -1))
    return wins + 0.5 * ties


@dataclass(frozen=True)
class Interval:
    """A point estimate with its bootstrap interval and how that interval was drawn."""

    estimate: float
    low: float
    high: float
    level: float
    resamples: int
    seed: int

    def to_json(self) -> dict:
        return {"estimate": self.estimate, "low": self.low, "high": self.high, "level": self.level,
                "resamples": self.resamples, "seed": self.seed}

    def above(self, threshold: float) -> bool:
        return self.low > threshold

    def below(self, threshold: float) -> bool:
        return self.high < threshold


@dataclass(frozen=True)
class Bootstrap:
    """How intervals are drawn: number of resamples, seed, confidence level."""

    resamples: int = DEFAULT_RESAMPLES
    seed: int = 0
    level: float = DEFAULT_LEVEL

    def generator(self, *key: str) -> np.random.Generator:
        """A generator for one estimate, from the seed and a stable hash of what is estimated."""
        words = [zlib.crc32(part.encode()) for part in key]
        return np.random.Generator(np.random.PCG64(np.random.SeedSequence([self.seed, *words])))

    def interval(self, estimate: float, samples: np.ndarray) -> Interval:
        """The percentile interval of bootstrap `samples` around `estimate`."""
        tail = 100.0 * (1.0 - self.level) / 2.0
        low, high = np.percentile(samples, [tail, 100.0 - tail])
        return Interval(float(estimate), float(low), float(high), self.level, self.resamples, self.seed)


def percentile_band(samples: np.ndarray, level: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-column percentile interval of bootstrap `samples` (resamples, points): (low, high).

    The same values as np.percentile's default (linear) method, read off the transposed,
    contiguous samples sorted along their rows: numpy's vectorised sort beats its selection
    (np.percentile, np.partition) along axis 0 several times over on a whole curve.
    """
    by_point = np.ascontiguousarray(np.asarray(samples, dtype=float).T)
    count = by_point.shape[1]
    tail = (1.0 - level) / 2.0
    positions = np.array([tail, 1.0 - tail]) * (count - 1)
    below = np.floor(positions).astype(int)
    above = np.minimum(below + 1, count - 1)
    ordered = np.sort(by_point, axis=1)
    values = ordered[:, below] + (positions - below) * (ordered[:, above] - ordered[:, below])
    return values[:, 0], values[:, 1]


def resample_indices(rng: np.random.Generator, runs: int, resamples: int) -> np.ndarray:
    """(resamples, runs) indices drawn with replacement: row r is the r-th bootstrap sample."""
    return rng.integers(0, runs, size=(resamples, runs))


def resampled_means(values: np.ndarray, rng: np.random.Generator, resamples: int) -> np.ndarray:
    """Bootstrap means over runs (axis 0) of `values` (runs, ...) -> (resamples, ...).

    The index draws are turned into counts so the mean is one matrix product, not a gather of
    resamples x runs x points values.
    """
    values = np.asarray(values, dtype=float)
    runs = values.shape[0]
    picks = resample_indices(rng, runs, resamples)
    offsets = (np.arange(resamples)[:, None] * runs + picks).ravel()
    counts = np.bincount(offsets, minlength=resamples * runs).reshape(resamples, runs)
    flat = values.reshape(runs, -1)
    # einsum's own loop, not BLAS: tiny products pay more for BLAS threads than they save
    means = np.einsum("rn,np->rp", counts.astype(float), flat) / runs
    return means.reshape((resamples, *values.shape[1:]))


def mean_samples(values: np.ndarray, bootstrap: Bootstrap, *key: str) -> np.ndarray:
    """Bootstrap means of one sample of runs, from the generator of `key`."""
    return resampled_means(values, bootstrap.generator(*key), bootstrap.resamples)


def stratified_resample(tasks: Sequence[np.ndarray], rng: np.random.Generator, resamples: int) -> np.ndarray:
    """Resample runs within each task; (resamples, total runs), tasks side by side in order."""
    columns = [np.asarray(scores, dtype=float)[resample_indices(rng, len(scores), resamples)]
               for scores in tasks]
    return np.concatenate(columns, axis=1)


def stratified_interval(tasks: Sequence[np.ndarray], statistic: Callable[[np.ndarray], np.ndarray],
                        bootstrap: Bootstrap, *key: str) -> Interval:
    """`statistic` (applied along the last axis) over runs x tasks, with its stratified interval."""
    pooled = np.concatenate([np.asarray(scores, dtype=float) for scores in tasks])
    samples = statistic(stratified_resample(tasks, bootstrap.generator(*key), bootstrap.resamples))
    return bootstrap.interval(float(statistic(pooled)), samples)


def improvement_interval(x_tasks: Sequence[np.ndarray], y_tasks: Sequence[np.ndarray],
                         bootstrap: Bootstrap, *key: str) -> Interval:
    """P(X > Y) averaged over tasks (x_tasks[i] and y_tasks[i] are one task's runs), with a
    stratified interval: each algorithm's runs are resampled within each task, independently."""
    rng = bootstrap.generator(*key)
    estimate = np.mean([probability_of_improvement(x, y) for x, y in zip(x_tasks, y_tasks)])
    per_task = []
    for x, y in zip(x_tasks, y_tasks):
        x_draws = np.asarray(x, dtype=float)[resample_indices(rng, len(x), bootstrap.resamples)]
        y_draws = np.asarray(y, dtype=float)[resample_indices(rng, len(y), bootstrap.resamples)]
        per_task.append(probability_of_improvement(x_draws, y_draws))
    return bootstrap.interval(float(estimate), np.mean(per_task, axis=0))
