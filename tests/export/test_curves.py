"""`igx export curves`: every evaluation point (or metric row) of the selected runs, exactly."""

from __future__ import annotations

import math
import sys

import pandas as pd

from clitools import igx
from export.runs_data import add_group


# pandas 3 reads every float back exactly by default and deprecates the option that did it before
EXACT_FLOATS = {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}


def read(path, **options) -> pd.DataFrame:
    """The table as written: ids and group hashes are text even when they happen to be all digits."""
    return pd.read_csv(path, dtype={"run_id": str, "group": str}, **options)


CURVE_COLUMNS = ["run_id", "group", "algo", "env", "seed", "frames", "return_mean", "return_std",
                 "episode_length_mean", "success_rate", "episodes"]


def test_csv_holds_every_point_and_the_configuration_keys_that_differ(homes, tmp_path):
    registry = homes.use("home")
    slow = add_group(registry, env="example_1", algo="ppo", seeds=[0, 1], group="5e0a11", config={"lr": 0.001})
    fast = add_group(registry, env="example_1", algo="ppo", seeds=[0, 1], group="fa57", config={"lr": 0.01, "note": "x"})
    other = add_group(registry, env="late_explore", algo="bc", seeds=[0], points=2)
    target = tmp_path / "curves.csv"
    result = igx("export", "curves", str(target))
    assert result.exit_code == 0, result.output
    table = read(target, **EXACT_FLOATS)
    assert list(table.columns) == CURVE_COLUMNS + ["config.frames", "config.lr", "config.note"]
    assert len(table) == 4 * 4 + 2
    runs = {run.id: run for run in registry.list_runs(limit=None)}
    for run_id in slow + fast + other:
        rows = table[table.run_id == run_id].sort_values("frames")
        points = registry.evaluations(run_id)
        assert list(rows.frames) == [p.frames for p in points]
        for column in ("return_mean", "return_std", "episode_length_mean", "success_rate", "episodes"):
            assert list(rows[column]) == [getattr(p, column) for p in points]  # exact: floats written in full
        run = runs[run_id]
        assert set(rows.group) == {run.group} and set(rows.seed) == {run.seed} and set(rows.algo) == {run.algo}
        assert set(rows["config.lr"]) == {run.config["lr"]}
    assert set(table[table.run_id.isin(fast)]["config.note"]) == {"x"}
    assert table[table.run_id.isin(slow)]["config.note"].isna().all()  # a key the group lacks reads empty

    narrowed = igx("export", "curves", str(target), "--group", "fa57", "--env", "example_1")
    assert narrowed.exit_code == 0, narrowed.output
    table = read(target)
    assert sorted(set(table.run_id)) == sorted(fast)
    assert list(table.columns) == CURVE_COLUMNS  # one group: no configuration key differs
    one = igx("export", "curves", str(target), fast[1][:6])
    assert one.exit_code == 0 and set(read(target).run_id) == {fast[1]}


def test_igx_tags_are_columns_of_their_own(homes, tmp_path):
    registry = homes.use("home")
    tagged, plain = add_group(registry, env="example_1", algo="ppo", seeds=[0, 1])
    assert igx("tag", tagged, "baseline=yes").exit_code == 0
    target = tmp_path / "curves.csv"
    assert igx("export", "curves", str(target)).exit_code == 0
    table = read(target)
    assert list(table.columns) == CURVE_COLUMNS + ["tag.baseline"]
    assert set(table[table.run_id == tagged]["tag.baseline"]) == {"yes"}
    assert table[table.run_id == plain]["tag.baseline"].isna().all()


def test_metrics_as_csv_and_parquet_read_back_exactly(homes, tmp_path):
    registry = homes.use("home")
    ids = add_group(registry, env="example_1", algo="ppo", seeds=[0, 1], points=5)
    expected = sorted((run_id, key, frames, value) for run_id in ids for key, frames, value in registry.metrics(run_id))
    assert any(math.isnan(row[3]) for row in expected)  # a NaN must survive both formats
    for name in ("metrics.csv", "metrics.parquet"):
        result = igx("export", "curves", str(tmp_path / name), "--metrics")
        assert result.exit_code == 0, result.output
        table = (pd.read_csv(tmp_path / name, **EXACT_FLOATS) if name.endswith(".csv")
                 else pd.read_parquet(tmp_path / name))
        assert list(table.columns) == ["run_id", "key", "frames", "value"]
        got = sorted(table.itertuples(index=False, name=None))
        assert [row[:3] for row in got] == [row[:3] for row in expected]
        assert all((math.isnan(a[3]) and math.isnan(b[3])) or a[3] == b[3] for a, b in zip(got, expected))
    curves = igx("export", "curves", str(tmp_path / "curves.parquet"))
    assert curves.exit_code == 0, curves.output
    assert len(pd.read_parquet(tmp_path / "curves.parquet")) == 2 * 5


def test_bad_requests_are_one_line_and_write_nothing(homes, tmp_path, monkeypatch):
    registry = homes.use("home")
    add_group(registry, env="example_1", algo="ppo", seeds=[0])
    wrong_suffix = igx("export", "curves", str(tmp_path / "curves.xlsx"))
    assert wrong_suffix.exit_code == 2 and ".csv or .parquet" in wrong_suffix.stderr
    assert len(wrong_suffix.stderr.strip().splitlines()) == 1
    nothing = igx("export", "curves", str(tmp_path / "none.csv"), "--algo", "bc")
    assert nothing.exit_code == 0 and "no runs match --algo bc" in nothing.stderr
    assert not (tmp_path / "none.csv").exists()
    unknown = igx("export", "curves", str(tmp_path / "c.csv"), "--status", "done")
    assert unknown.exit_code == 2 and "unknown status 'done'" in unknown.stderr
    for module in [name for name in sys.modules if name.split(".")[0] in ("pyarrow", "fastparquet")]:
        monkeypatch.delitem(sys.modules, module)
    for engine in ("pyarrow", "fastparquet"):  # a None entry is how Python says "not importable"
        monkeypatch.setitem(sys.modules, engine, None)
    no_engine = igx("export", "curves", str(tmp_path / "c.parquet"))
    assert no_engine.exit_code == 2 and "pip install 'igx[parquet]'" in no_engine.stderr
    assert len(no_engine.stderr.strip().splitlines()) == 1 and not (tmp_path / "c.parquet").exists()
