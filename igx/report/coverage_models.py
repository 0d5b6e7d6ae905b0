"""The synthetic cells of the coverage simulation (`coverage.py`): models of a cell's per-seed
scores whose true mean is known exactly (clipped normal, Beta, solve-or-fail, scores measured by
evaluation episodes), and the scenarios, pairs of such cells, whose comparisons it simulates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class Draw:
    """Per-seed scores of one cell in every trial, (trials, seeds), and their episode-noise
    variances (None where the scores carry no evaluation noise)."""

    scores: np.ndarray
    noise_var: np.ndarray | None = None


def _normal_cdf(x: float) -> float:
    return 0.5 * math.erfc(-x / math.sqrt(2.0))


def _normal_density(x: float) -> float:
    return math.exp(-0.5 * x * x) / math.sqrt(2.0 * math.pi)


@dataclass(frozen=True)
class ClippedNormal:
    """Normal seed-to-seed spread, clipped to [0, 1] as returns are."""

    mean: float
    sd: float

    def true_mean(self) -> float:
        """E[clip(X, 0, 1)], exactly: 0 * P(X < 0) + 1 * P(X > 1) + E[X; 0 <= X <= 1]."""
        if self.sd == 0.0:
            return min(max(self.mean, 0.0), 1.0)
        low, high = (0.0 - self.mean) / self.sd, (1.0 - self.mean) / self.sd
        inside = _normal_cdf(high) - _normal_cdf(low)
        return (1.0 - _normal_cdf(high)) + self.mean * inside + self.sd * (_normal_density(low) - _normal_density(high))

    def draw(self, rng: np.random.Generator, trials: int, seeds: int) -> Draw:
        return Draw(np.clip(rng.normal(self.mean, self.sd, size=(trials, seeds)), 0.0, 1.0))


@dataclass(frozen=True)
class BetaScores:
    """Skewed seed-to-seed spread: Beta(a, b)."""

    a: float
    b: float

    def true_mean(self) -> float:
        return self.a / (self.a + self.b)

    def draw(self, rng: np.random.Generator, trials: int, seeds: int) -> Draw:
        return Draw(rng.beta(self.a, self.b, size=(trials, seeds)))


@dataclass(frozen=True)
class SolveOrFail:
    """A seed solves the task (score `solved`) with probability `p_solve`, else fails (`failed`)."""

    p_solve: float
    solved: float = 0.9
    failed: float = 0.05

    def true_mean(self) -> float:
        return self.p_solve * self.solved + (1.0 - self.p_solve) * self.failed

    def draw(self, rng: np.random.Generator, trials: int, seeds: int) -> Draw:
        solves = rng.random(size=(trials, seeds)) < self.p_solve
        return Draw(np.where(solves, self.solved, self.failed))


@dataclass(frozen=True)
class Evaluated:
    """Scores measured by evaluation episodes, as igx measures them.

    Each seed's success probability is drawn from `skill` (a model above; a constant when its sd
    is 0: seeds that train alike); its score is the mean over `points` evaluation points of the
    mean return of `episodes` episodes, each returning `reward` on success and 0 otherwise. Each
    point stores return_std (np.std of its episodes' returns, as igx.agents.evaluate does) and
    episodes; noise_var is what a caller computes from them: the mean over the points of
    return_std^2 / episodes, divided by the number of points.
    """

    skill: ClippedNormal | BetaScores
    points: int
    episodes: int
    reward: float = 0.9

    def true_mean(self) -> float:
        return self.reward * self.skill.true_mean()

    def draw(self, rng: np.random.Generator, trials: int, seeds: int) -> Draw:
        skill = self.skill.draw(rng, trials, seeds).scores
        successes = rng.binomial(self.episodes, skill[..., None], size=(trials, seeds, self.points))
        rate = successes / self.episodes
        point_means = self.reward * rate
        return_std = self.reward * np.sqrt(rate * (1.0 - rate))  # np.std of 0/reward returns
        noise_var = (return_std ** 2 / self.episodes).mean(axis=-1) / self.points
        return Draw(point_means.mean(axis=-1), noise_var)


class CellModel(Protocol):
    """How a cell's per-seed scores are drawn, and their true mean."""

    def true_mean(self) -> float: ...

    def draw(self, rng: np.random.Generator, trials: int, seeds: int) -> Draw: ...


@dataclass(frozen=True)
class Scenario:
    """Two independent cells, a and b; the comparison is of mean(a) - mean(b)."""

    name: str
    text: str
    a: CellModel
    b: CellModel
    asserted: bool = True  # held to the coverage bar by the tests
    cells_from: int = 3  # the fewest seeds at which each cell's own interval is held to it too
    b_seeds: int | None = None  # cell b's seed count, when not the row's (cell a always has the row's)

    def true_difference(self) -> float:
        return self.a.true_mean() - self.b.true_mean()


SCENARIOS = (
    Scenario("normal", "N(0.60, 0.10) vs N(0.50, 0.10), clipped to [0, 1]",
             ClippedNormal(0.60, 0.10), ClippedNormal(0.50, 0.10)),
    Scenario("unequal", "unequal spreads: N(0.70, 0.20) clipped vs N(0.40, 0.03)",
             ClippedNormal(0.70, 0.20), ClippedNormal(0.40, 0.03)),
    Scenario("ceiling", "near the ceiling: N(0.95, 0.08) clipped (27% of seeds at 1) vs N(0.85, 0.08); "
             "the first cell's own interval is held to the bar from 5 seeds (about 0.925 at 3)",
             ClippedNormal(0.95, 0.08), ClippedNormal(0.85, 0.08), cells_from=5),
    Scenario("uneven", "uneven seed counts: N(0.60, 0.10) at the row's seeds vs N(0.50, 0.05) at 10 seeds",
             ClippedNormal(0.60, 0.10), ClippedNormal(0.50, 0.05), b_seeds=10),
    Scenario("beta", "skewed both ways: Beta(2, 8) vs Beta(8, 2)",
             BetaScores(2.0, 8.0), BetaScores(8.0, 2.0)),
    Scenario("episodes", "success ~ Beta(14, 6) vs Beta(12, 8), each score 2 points x 32 episodes",
             Evaluated(BetaScores(14.0, 6.0), points=2, episodes=32),
             Evaluated(BetaScores(12.0, 8.0), points=2, episodes=32)),
    Scenario("alike", "seeds train alike (success 0.80 vs 0.70), only episode noise: 2 points x 8 episodes",
             Evaluated(ClippedNormal(0.80, 0.0), points=2, episodes=8),
             Evaluated(ClippedNormal(0.70, 0.0), points=2, episodes=8)),
    Scenario("solve-or-fail", "each seed solves (0.9) or fails (0.05): P 0.8 vs 0.5 (no interval "
             "from 3 seeds covers it: not asserted)",
             SolveOrFail(0.8), SolveOrFail(0.5), asserted=False),
)
BY_NAME = {scenario.name: scenario for scenario in SCENARIOS}
