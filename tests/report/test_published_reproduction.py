"""The published Minigrid Figure 2 (docs/reproduction/minigrid/) is the whole grid at the paper's
budget, and anyone can rebuild its table, its verdicts and its curves from the committed bundle.

What this checks is the page's honesty: the committed `table.md`, `claims.md` and curves are what
`igx compare` and `igx export curves` give on the runs the bundle carries, byte for byte, and the
runs are every map x algorithm of the grid, each trained over 2^20 frames with the paper's
evaluation schedule (the bit-exact re-training of some of them is tests/agents/test_reproduction.py).
"""

import csv
import gzip
import io
from pathlib import Path

import pytest

import environments
from clitools import igx
from igx.report import grid

PUBLISHED = Path(__file__).resolve().parent.parent.parent / "docs" / "reproduction" / "minigrid"
SEEDS = 4  # docs/reproduction/minigrid/README.md says why four
SCHEDULE = list(range(0, 2**20 + 1, 8192))  # the paper's: every 8,192 frames from 0, 512 episodes each


def published_curves() -> list[dict]:
    with gzip.open(PUBLISHED / "curves.csv.gz", "rt", newline="") as table:
        return list(csv.DictReader(table))


def test_the_published_curves_hold_the_whole_grid_at_the_papers_budget():
    runs: dict[tuple[str, str, int], list[dict]] = {}
    for row in published_curves():
        runs.setdefault((row["algo"], row["env"], int(row["seed"])), []).append(row)
    maps = [info.id for info in environments.list_envs() if info.family == grid.MINIGRID]
    assert len(maps) == 8
    expected = {(algo, env, seed) for algo in grid.grid_algorithm_ids() for env in maps for seed in range(SEEDS)}
    assert set(runs) == expected
    for key, rows in runs.items():
        assert [int(row["frames"]) for row in rows] == SCHEDULE, key
        assert {row["episodes"] for row in rows} == {"512"}, key


@pytest.fixture(scope="module")
def rebuilt(tmp_path_factory):
    """A fresh registry holding the committed bundle, as a reader of the page would make it."""
    home = tmp_path_factory.mktemp("published") / "home"
    patch = pytest.MonkeyPatch()
    patch.setenv("IGX_HOME", str(home))
    patch.delenv("IGX_DATABASE_URL", raising=False)
    imported = igx("import", str(PUBLISHED / "bundle.zip"))
    assert imported.exit_code == 0, imported.output
    yield home
    patch.undo()


def test_the_bundle_rebuilds_the_published_table(rebuilt):
    table = igx("compare", "--markdown")
    assert table.exit_code == 0, table.output
    assert table.stdout == (PUBLISHED / "table.md").read_text()


def test_the_bundle_rebuilds_the_published_verdicts(rebuilt):
    claims = igx("compare", "--claims", "--markdown")
    assert claims.exit_code == 0, claims.output
    assert claims.stdout == (PUBLISHED / "claims.md").read_text()
    assert "| M4 | supported" in claims.stdout  # a control: the page's verdicts are not all empty


def test_the_bundle_rebuilds_the_published_curves(rebuilt, tmp_path):
    out = tmp_path / "curves.csv"
    exported = igx("export", "curves", str(out), "--status", "finished")
    assert exported.exit_code == 0, exported.output
    assert list(csv.DictReader(io.StringIO(out.read_text()))) == published_curves()
