"""`igx show` prints a run's training metrics, one metric's series with --metric, and JSON."""

import json

from typer.testing import CliRunner

from igx.bench.registry_fill import add_run
from igx.cli import app
from igx.runs.registry import Registry


def igx(*args):
    return CliRunner().invoke(app, list(args), catch_exceptions=False)


def filled_run():
    with Registry() as registry:
        run = add_run(registry, env="late_explore", algo="elf", seed=0, frames=[4096], returns=[0.5])
        registry.add_metrics(run.id, [("explorer/diag/approx_kl", 4096, 0.01), ("explorer/diag/approx_kl", 8192, 0.17),
                                      ("explorer/diag/approx_kl", 12288, 0.04), ("follower/loss/expert_ce", 4096, 0.6)])
    return run


def test_show_lists_each_metric_with_last_trend_min_and_max(igx_home):
    run = filled_run()
    shown = igx("show", run.id)
    assert shown.exit_code == 0, shown.output
    line = next(l for l in shown.stdout.splitlines() if "explorer/diag/approx_kl" in l)
    # the trend: 0.01 lowest, 0.17 highest, 0.04 at (0.04 - 0.01) / 0.16 of the way: level 1 of 0..7
    assert line.split()[1:] == ["0.04", "▁█▂", "0.01", "0.17", "12288"]
    data = json.loads(igx("show", run.id, "--json").stdout)
    assert data["metrics"]["explorer/diag/approx_kl"] == {"frames": 12288, "last": 0.04, "min": 0.01, "max": 0.17,
                                                          "updates": 3, "trend": "▁█▂"}


def test_the_trend_is_the_mean_of_each_stretch_between_the_lowest_and_highest():
    from igx.cli.show import sparkline

    assert sparkline([1, 1, 1, 1, 5, 5, 5, 5], width=2) == "▁█"
    assert sparkline(list(range(16)), width=8) == "▁▂▃▄▅▆▇█"  # stretch means 0.5, 2.5, ..., 14.5
    assert sparkline([2.0] * 5) == "▄▄▄▄▄"  # constant: mid-height, one character per update
    assert sparkline([float("nan"), 1.0, 3.0], width=3) == " ▁█"
    assert sparkline([]) == ""


def test_one_metric_series_and_an_unknown_one(igx_home):
    run = filled_run()
    series = json.loads(igx("show", run.id, "--metric", "explorer/diag/approx_kl", "--json").stdout)
    assert series["points"] == [[4096, 0.01], [8192, 0.17], [12288, 0.04]]
    table = igx("show", run.id, "--metric", "explorer/diag/approx_kl")
    assert table.exit_code == 0 and "0.17" in table.stdout
    unknown = igx("show", run.id, "--metric", "explorer/diag/kl")
    assert unknown.exit_code == 2 and "has no metric 'explorer/diag/kl'" in unknown.output
    assert "explorer/diag/approx_kl" in unknown.output and "Traceback" not in unknown.output
