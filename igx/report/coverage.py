"""How often a 95% interval covers the truth, on synthetic cells whose true means are known.

`python -m igx.report.coverage` prints, per scenario and seed count (2, 3, 5, 10), the share of
simulated comparisons whose 95% interval of a difference of two cells' means covers the true
difference, and the worse of the two cells' own intervals (a mean against a threshold), for:
- "new": igx.report.intervals (skew-corrected t over seeds, episode-noise floor, a conservative
  Welch df for the difference);
- "old": the percentile bootstrap over seeds (`stats.mean_samples` per cell, then
  `Bootstrap.interval` of the difference of the samples, as verdicts.Ordering has done);
- "welch": "new" with Welch-Satterthwaite's df alone for the difference (why `difference_df`).
tests/report/test_coverage.py holds the new method to >= 0.93 on every asserted scenario, and
prints nothing: `python -m igx.report.coverage [--trials N] [--seed S]` prints the table (about
5 minutes at the default 4000 trials on 2 busy cores, nearly all of it the old bootstrap).

Scores are final returns in [0, 1]. A scenario draws both cells' per-seed scores for all trials
at once (numpy); each trial's difference is then computed by the real code (`MeanEstimate.minus`
and `bounds`, or the bootstrap), one trial at a time, and the new cells' own intervals by
`intervals.cell_bounds`, all at once.
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass

import numpy as np

from igx.report import intervals
from igx.report.coverage_models import BY_NAME, SCENARIOS, ClippedNormal, Draw, Scenario
from igx.report.stats import Bootstrap, mean_samples

LEVEL = 0.95
SEED_COUNTS = (3, 5, 10)  # held to the bar by the tests
SHOWN_SEED_COUNTS = (2, *SEED_COUNTS)  # 2 seeds: shown, not held (df = 1)
METHODS = ("new", "old", "welch")  # welch: "new" with Welch-Satterthwaite's df alone, for comparison


@dataclass(frozen=True)
class Coverage:
    """Shares of trials whose interval covered the true difference, and each cell's true mean;
    the mean width of the interval of the difference."""

    difference: float
    a: float
    b: float
    width: float


def _old_trial(a: Draw, b: Draw, trial: int, bootstrap: Bootstrap, key: tuple[str, ...]) -> tuple:
    first = mean_samples(a.scores[trial], bootstrap, *key, "a", str(trial))
    second = mean_samples(b.scores[trial], bootstrap, *key, "b", str(trial))
    mean_a, mean_b = float(a.scores[trial].mean()), float(b.scores[trial].mean())
    difference = bootstrap.interval(mean_a - mean_b, first - second)
    cells = bootstrap.interval(mean_a, first), bootstrap.interval(mean_b, second)
    return (difference.low, difference.high), *((c.low, c.high) for c in cells)


def simulate(method: str, seeds: int, trials: int, scenario: Scenario | str, rng_seed: int) -> Coverage:
    """`trials` comparisons of the scenario's two cells with `seeds` seeds each, by `method`."""
    scenario = BY_NAME[scenario] if isinstance(scenario, str) else scenario
    if method not in METHODS:
        raise ValueError(f"method is one of {METHODS}, got {method!r}")
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([rng_seed, seeds])))
    a, b = scenario.a.draw(rng, trials, seeds), scenario.b.draw(rng, trials, scenario.b_seeds or seeds)
    truths = scenario.true_difference(), scenario.a.true_mean(), scenario.b.true_mean()
    if method != "old":
        return _new_coverage(a, b, truths, plain_welch=method == "welch")
    return _old_coverage(a, b, truths, ("coverage", scenario.name, str(seeds), str(rng_seed)))


def _covered(low: np.ndarray, high: np.ndarray, truth: float) -> float:
    return float(np.mean((low <= truth) & (truth <= high)))


def _welch(first: intervals.MeanEstimate, second: intervals.MeanEstimate) -> intervals.MeanEstimate:
    """`first.minus(second)` with Welch-Satterthwaite's df in place of `difference_df`'s."""
    difference = first.minus(second)
    return dataclasses.replace(difference, df=intervals.welch_df(first, second))


def _new_coverage(a: Draw, b: Draw, truths: tuple[float, float, float], plain_welch: bool = False) -> Coverage:
    """Each trial's difference by `MeanEstimate.minus(...).bounds()`, one trial at a time (its df
    is the trial's own); each cell's interval by `cell_bounds`, all trials at once."""
    first, second = intervals.mean_estimates(a.scores, a.noise_var), intervals.mean_estimates(b.scores, b.noise_var)
    subtract = _welch if plain_welch else intervals.MeanEstimate.minus
    bounds = np.array([subtract(x, y).bounds(LEVEL) for x, y in zip(first, second)])
    cells = [_covered(*intervals.cell_bounds(draw.scores, draw.noise_var, LEVEL), truth)
             for draw, truth in ((a, truths[1]), (b, truths[2]))]
    width = float(np.mean(bounds[:, 1] - bounds[:, 0]))
    return Coverage(_covered(bounds[:, 0], bounds[:, 1], truths[0]), *cells, width)


def _old_coverage(a: Draw, b: Draw, truths: tuple[float, float, float], key: tuple[str, ...]) -> Coverage:
    """The percentile bootstrap over seeds, trial by trial, as `summary` and `verdicts` draw it."""
    bootstrap = Bootstrap(level=LEVEL)
    found = np.array([_old_trial(a, b, trial, bootstrap, key) for trial in range(a.scores.shape[0])])
    shares = [_covered(found[:, k, 0], found[:, k, 1], truth) for k, truth in enumerate(truths)]
    return Coverage(*shares, float(np.mean(found[:, 0, 1] - found[:, 0, 0])))


def cell_coverage(scenario: Scenario | str, seeds: int, trials: int, rng_seed: int) -> tuple[float, float]:
    """The share of `trials` draws of each cell (a, b) whose new 95% interval of its mean covers
    its true mean: all draws at once, through `intervals.cell_bounds` (the same numbers as
    `mean_estimate(...).bounds()`, tests/report/test_intervals.py checks it), so it affords many."""
    scenario = BY_NAME[scenario] if isinstance(scenario, str) else scenario
    shares = []
    for stream, (cell, count) in enumerate(((scenario.a, seeds), (scenario.b, scenario.b_seeds or seeds))):
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([rng_seed, seeds, 1 + stream])))
        draw = cell.draw(rng, trials, count)
        low, high = intervals.cell_bounds(draw.scores, draw.noise_var, LEVEL)
        truth = cell.true_mean()
        shares.append(float(np.mean((low <= truth) & (truth <= high))))
    return shares[0], shares[1]


def coverage(method: str, seeds: int, trials: int, scenario: Scenario | str, rng_seed: int) -> float:
    """The share of trials whose 95% interval of mean(a) - mean(b) covers the true difference."""
    return simulate(method, seeds, trials, scenario, rng_seed).difference


@dataclass(frozen=True)
class FamilyError:
    """Shares of trials in which a family of true-null comparisons had any rejected."""

    unadjusted: float
    holm: float


NULL_CELL = ClippedNormal(0.5, 0.1)  # both sides of every comparison: each null is true


def family_error(comparisons: int, seeds: int, trials: int, rng_seed: int, alpha: float = 0.05) -> FamilyError:
    """How often a claim of `comparisons` differences, all truly 0, rejects at least one at
    `alpha`: each p-value on its own, and Holm-adjusted (the family-wise error it controls)."""
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([rng_seed, seeds, comparisons])))
    a = NULL_CELL.draw(rng, trials * comparisons, seeds).scores.reshape(trials, comparisons, seeds)
    b = NULL_CELL.draw(rng, trials * comparisons, seeds).scores.reshape(trials, comparisons, seeds)
    first = intervals.mean_estimates(a.reshape(-1, seeds))
    second = intervals.mean_estimates(b.reshape(-1, seeds))
    p_values = np.array([x.minus(y).p_value(0.0) for x, y in zip(first, second)]).reshape(trials, comparisons)
    unadjusted = int(np.sum(p_values.min(axis=1) < alpha))
    holm = sum(min(intervals.holm(list(row))) < alpha for row in p_values)
    return FamilyError(unadjusted / trials, holm / trials)


def table(trials: int, rng_seed: int) -> str:
    """The coverage table: scenario x seeds x method -> coverage of the difference, of the worse
    of the two cells' own intervals, and the mean width of the difference's interval."""
    cell_trials = 5 * trials
    head = (f"{'scenario':<14} {'seeds':>5}  {'new: diff':>9} {'cell':>6} {'width':>6}  {'old: diff':>9} {'cell':>6}"
            f" {'width':>6}  {'welch: diff':>11} {'width':>6}")
    lines = [f"95% interval coverage, rng seed {rng_seed}: {trials} comparisons per row; new cell: "
             f"{cell_trials} draws of each cell; old cell: the comparisons' cells; welch: new with "
             "Welch-Satterthwaite's df alone", head]
    for scenario in SCENARIOS:
        for seeds in SHOWN_SEED_COUNTS:
            new = simulate("new", seeds, trials, scenario, rng_seed)
            new_cell = min(cell_coverage(scenario, seeds, cell_trials, rng_seed))
            old = simulate("old", seeds, trials, scenario, rng_seed)
            welch = simulate("welch", seeds, trials, scenario, rng_seed)
            held = scenario.asserted and seeds in SEED_COUNTS
            mark = "" if held else "  not asserted"
            mark += "" if not held or seeds >= scenario.cells_from else "  (cells not asserted)"
            lines.append(f"{scenario.name:<14} {seeds:>5}  {new.difference:>9.3f} {new_cell:>6.3f} {new.width:>6.3f}"
                         f"  {old.difference:>9.3f} {min(old.a, old.b):>6.3f} {old.width:>6.3f}"
                         f"  {welch.difference:>11.3f} {welch.width:>6.3f}{mark}")
    family = family_error(24, 3, max(trials // 10, 100), rng_seed)
    lines.append(f"family of 24 true-null comparisons at 3 seeds, any rejected at 0.05: "
                 f"{family.unadjusted:.3f} unadjusted, {family.holm:.3f} Holm-adjusted")
    lines.append("")
    lines.extend(f"{s.name}: {s.text}" for s in SCENARIOS)
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m igx.report.coverage", description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=4000, help="simulated comparisons per row")
    parser.add_argument("--seed", type=int, default=0, help="seed of the simulation")
    arguments = parser.parse_args(argv)
    print(table(arguments.trials, arguments.seed))


if __name__ == "__main__":
    main()
