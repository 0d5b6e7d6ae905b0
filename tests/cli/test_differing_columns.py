"""Runs of one name from several configuration groups are told apart: `igx ls` and `igx compare`
show the configuration keys that differ between those groups as columns, and `--group` takes a
unique prefix of a group hash (an ambiguous one names the candidates)."""

import pytest

from clitools import igx, igx_json
from igx.bench.registry_fill import add_run
from igx.cli.output import differing_config_keys
from igx.runs.registry import Registry

FRAMES = [2048 * (i + 1) for i in range(4)]
FAST = "aa1100000000"  # two groups of example_1 x ppo whose hashes share the prefix "aa"
SLOW = "aa2200000000"
ELF = "bb3300000000"


@pytest.fixture
def two_configurations(igx_home):
    with Registry() as registry:
        for seed in range(2):
            add_run(registry, env="example_1", algo="ppo", seed=seed, frames=FRAMES, returns=[0.2, 0.4, 0.6, 0.8],
                    group=FAST, config={"lr": 0.001, "epochs": 4, "hidden_size": 64})
            add_run(registry, env="example_1", algo="ppo", seed=seed, frames=FRAMES, returns=[0.1, 0.2, 0.3, 0.4],
                    group=SLOW, config={"lr": 0.0003, "epochs": 4, "hidden_size": 64})
            # another algorithm: its own coefficient differs from PPO's configuration, but its name
            # tells it apart already, so it adds no column
            add_run(registry, env="example_1", algo="elf", seed=seed, frames=FRAMES, returns=[0.5] * 4,
                    group=ELF, config={"lr": 0.001, "epochs": 4, "hidden_size": 64, "shaping_coef": 2.0})
    return igx_home


def header(table: str) -> list[str]:
    return table.splitlines()[0].split()


def test_ls_shows_the_keys_that_differ_between_groups_of_one_name(two_configurations):
    table = igx("ls").stdout
    assert header(table) == ["id", "name", "status", "lr", "frames", "last", "eval", "age"]
    rows = [line.split() for line in table.splitlines()[1:]]
    lr_by_group = {}
    for run in igx_json("ls", "--json"):
        (row,) = [r for r in rows if r[0] == run["id"]]
        lr_by_group.setdefault(run["group"], set()).add(row[3])
    assert lr_by_group == {FAST: {"0.001"}, SLOW: {"0.0003"}, ELF: {"0.001"}}
    one_group = igx("ls", "--group", "aa1").stdout  # a single group on screen: nothing to tell apart
    assert header(one_group) == ["id", "name", "status", "frames", "last", "eval", "age"]


def test_compare_shows_the_differing_keys_beside_the_algorithm(two_configurations):
    markdown = igx("compare", "--markdown", "--resamples", "100").stdout
    assert "| env | algo | lr | seeds | frames |" in markdown
    rows = [line for line in markdown.splitlines() if line.startswith("| example_1 | PPO")]
    assert sorted(line.split(" | ")[2] for line in rows) == ["0.0003", "0.001"]
    rich = igx("compare", "--resamples", "100").stdout
    assert " lr " in rich.splitlines()[2]  # the Rich table's header row
    single = igx("compare", "--markdown", "--resamples", "100", "--group", "aa2").stdout
    assert "| env | algo | seeds | frames |" in single and "0.0003" not in single


def test_group_prefixes_select_and_ambiguous_ones_name_the_candidates(two_configurations):
    assert {run["group"] for run in igx_json("ls", "--json", "--group", "aa2")} == {SLOW}
    assert {run["group"] for run in igx_json("ls", "--json", "--group", SLOW)} == {SLOW}
    cells = igx_json("compare", "--json", "--group", "aa1", "--group", "bb")["cells"]
    assert {(c["algo"], c["group"]) for c in cells} == {("ppo", FAST), ("elf", ELF)}
    for args in (("ls", "--group", "aa"), ("compare", "--group", "aa")):
        result = igx(*args)
        assert result.exit_code == 2, result.output
        assert f"--group aa is ambiguous: it is the prefix of groups {FAST}, {SLOW}" in result.output
        assert len(result.output.strip().splitlines()) == 1


def test_a_group_prefix_that_matches_nothing_beside_one_that_does_is_named(two_configurations):
    result = igx("compare", "--json", "--group", "aa1", "--group", "cc")
    assert result.exit_code == 0 and "no runs match --group cc" in result.stderr


def test_differing_keys_compare_groups_of_one_name_only():
    groups = [(("open", "ppo"), "g1", {"lr": 0.1, "epochs": 4, "seed": 0}),
              (("open", "ppo"), "g2", {"lr": 0.1, "epochs": 8, "seed": 1}),
              (("open", "elf"), "g3", {"lr": 0.5, "shaping_coef": 2.0}),
              (("late_explore", "ppo"), "g4", {"lr": 0.2})]
    assert differing_config_keys(groups) == ["epochs"]  # not the seed, not lr across names
    assert differing_config_keys(groups[:1] + groups[2:]) == []
    missing = [(("open", "ppo"), "g1", {"lr": 0.1}), (("open", "ppo"), "g2", {"lr": 0.1, "recurrence": 64})]
    assert differing_config_keys(missing) == ["recurrence"]  # a key only one group has differs too
