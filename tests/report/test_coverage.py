"""The coverage proof of igx.report.intervals: on synthetic cells with known true means,
the 95% interval of a difference, and each cell's own interval, covers the truth at least 93% of
the time at 3, 5 and 10 seeds; the percentile bootstrap over seeds that igx used before does not."""

import numpy as np
import pytest

from igx.report import coverage
from igx.report.coverage import SEED_COUNTS, cell_coverage, family_error, simulate
from igx.report.coverage_models import SCENARIOS, ClippedNormal

BAR = 0.93
TRIALS = 2000  # comparisons per scenario and seed count (14,000 per seed count): share sd ~0.005
CELL_TRIALS = 40_000  # draws of each cell, vectorised: share sd ~0.0012 (beta's cells sit at ~0.935)
ASSERTED = [scenario for scenario in SCENARIOS if scenario.asserted]


@pytest.mark.parametrize("scenario", ASSERTED, ids=lambda s: s.name)
def test_new_interval_of_a_difference_covers_at_3_5_and_10_seeds(scenario):
    for seeds in SEED_COUNTS:
        found = simulate("new", seeds, TRIALS, scenario, rng_seed=0)
        assert found.difference >= BAR, (scenario.name, seeds, found)


@pytest.mark.parametrize("scenario", ASSERTED, ids=lambda s: s.name)
def test_new_interval_of_each_cell_covers_its_mean_at_3_5_and_10_seeds(scenario):
    for seeds in SEED_COUNTS:
        if seeds >= scenario.cells_from:
            found = cell_coverage(scenario, seeds, CELL_TRIALS, rng_seed=0)
            assert min(found) >= BAR, (scenario.name, seeds, found)


def test_the_old_bootstrap_over_seeds_falls_short_at_3_seeds():
    """The control: the same simulation tells a bad method from a good one."""
    old = simulate("old", 3, 400, "normal", rng_seed=0)
    assert old.difference < BAR and max(old.a, old.b) < BAR, old
    assert coverage.coverage("new", 3, 400, "normal", rng_seed=0) >= BAR


def test_every_scenario_but_the_documented_one_is_held_to_the_bar():
    assert {s.name for s in SCENARIOS if not s.asserted} == {"solve-or-fail"}
    assert len(ASSERTED) >= 5


def test_the_true_mean_of_a_clipped_normal_is_exact():
    rng = np.random.default_rng(0)
    for cell in (ClippedNormal(0.95, 0.08), ClippedNormal(0.70, 0.20), ClippedNormal(0.05, 0.1)):
        draws = cell.draw(rng, 400_000, 1).scores
        assert cell.true_mean() == pytest.approx(draws.mean(), abs=4 * draws.std() / np.sqrt(draws.size))
    assert ClippedNormal(1.2, 0.0).true_mean() == 1.0


def test_holm_controls_the_family_wise_error_of_a_24_comparison_claim():
    found = family_error(comparisons=24, seeds=3, trials=300, rng_seed=0)
    assert found.unadjusted > 0.3  # each at 0.05 alone: a third or more of such claims reject something
    assert found.holm <= 0.07, found  # 0.05 and the simulation's own noise (sd ~0.013)


def test_the_table_prints_every_scenario_seed_count_and_method(capsys):
    coverage.main(["--trials", "10", "--seed", "3"])
    printed = capsys.readouterr().out
    for scenario in SCENARIOS:
        rows = [line for line in printed.splitlines() if line.startswith(scenario.name + " ")]
        assert [int(row.split()[1]) for row in rows] == [2, 3, 5, 10]
    assert "new: diff" in printed and "old: diff" in printed and "Holm-adjusted" in printed
