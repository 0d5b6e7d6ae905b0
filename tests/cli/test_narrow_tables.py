"""Every table reads whole in an 80-column terminal: rendered 80 wide, no cell is cut short ('…'),
no word that matters is broken, every header is there; and `--help` shows no `<bool>` beside flags."""

import re

import pytest
from rich.console import Console

from clitools import igx
from igx.bench.registry_fill import add_run
from igx.cli import output
from igx.cli.catalog import algorithms_table, environments_table
from igx.runs.registry import Registry

WIDTH = 80


def rendered(renderable) -> str:
    console = Console(width=WIDTH, record=True, file=open("/dev/null", "w"), color_system=None)
    console.print(renderable)
    return console.export_text()


def words(text: str) -> set[str]:
    return set(re.split(r"[\s│┃]+", text))


def assert_fits(text: str) -> None:
    assert "…" not in text
    assert max(len(line.rstrip()) for line in text.splitlines()) <= WIDTH


@pytest.fixture
def terminal_80(monkeypatch):
    """The commands' stdout as a terminal 80 columns wide shows it."""
    monkeypatch.setattr(output, "stdout", Console(width=WIDTH, soft_wrap=True, color_system=None))


def test_algorithm_table_keeps_every_id_and_term_whole():
    from igx.agents import spec

    rows = [spec.describe(a) for a in spec.ALGORITHMS]
    text = rendered(algorithms_table(rows))
    assert_fits(text)
    assert {"algorithm", "stream", "terms"} <= words(text)
    shown = words(text)
    for row in rows:
        assert row["id"] in shown
        for stream in row["streams"]:
            assert stream["name"] in shown and stream["data_policy"] in shown
            for term in (*stream["losses"], *stream["rewards"]):
                assert f"{term['coef']}={term['value']:g}" in shown and term["term"] in shown


def test_environment_table_keeps_every_id_whole():
    import environments

    infos = environments.list_envs()
    text = rendered(environments_table(infos))
    assert_fits(text)
    assert {"id", "gym", "paper", "name", "size", "max", "steps", "V_E", "V*_L", "gap"} <= words(text)
    for info in infos:
        assert info.id in words(text) and info.gym_id in words(text)


@pytest.fixture
def long_names(igx_home):
    """Runs with the longest names igx makes and with typical ones, two configurations of each
    name, tags and a note."""
    with Registry() as registry:
        made = []
        for env, algo in (("early_explore_1", "teacher_distill_ppo"), ("late_explore", "elf")):
            for seed, lr in ((10, 0.001), (11, 0.0003)):
                config = {"lr": lr, **({"distill_fraction": seed / 40} if algo == "teacher_distill_ppo" else {})}
                made.append(add_run(registry, env=env, algo=algo, seed=seed, frames=[8192, 16384], returns=[0.25, 0.5],
                                    group=f"{len(made):012x}", config=config))
        registry.set_tags([made[0].id, made[2].id], {"purpose": "baseline-for-the-ablation", "owner": "someone"})
        registry.add_note(made[0].id, "a note long enough to need more than one line in an 80-column terminal, "
                                      "which wraps instead of being cut")
    return made


def test_ls_fits_with_differing_columns_and_tags(long_names, terminal_80):
    text = igx("ls").stdout
    assert_fits(text)
    headers = {"id", "name", "status", "distill_", "fraction", "lr", "frames", "last", "eval", "age", "tags"}
    assert headers <= words(text)
    for run in long_names:  # ids and values stay whole; the longest names fold, but are not cut
        assert {run.id, run.status, f"{run.config['lr']:g}"} <= words(text)
        assert f"{run.config.get('distill_fraction', '-')}" in words(text)
    typical = igx("ls", "--env", "late_explore").stdout
    assert_fits(typical)
    for run in long_names[2:]:  # names of a usual length stay whole beside the tags
        assert {run.id, run.name} <= words(typical)
    assert "tags" in words(typical) and "owner=" in typical  # the tags give way first: they fold


def test_show_fits(long_names, terminal_80):
    text = igx("show", long_names[0].id).stdout
    assert "…" not in text
    assert "notes (1)" in text and "baseline-for-the-ablation" in text and "cut" in words(text)


def test_compare_and_info_fit(long_names, terminal_80):
    text = igx("compare", "--resamples", "50").stdout
    assert "…" not in text
    assert {"env", "algo", "lr", "seeds", "frames", "final", "return", "AUC"} <= words(text)
    assert "…" not in igx("info").stdout


@pytest.mark.parametrize("command", [(), ("ls",), ("show",), ("tag",), ("note",), ("compare",), ("run",),
                                     ("resume",), ("rm",), ("stop",), ("algos",), ("envs",), ("info",)])
def test_help_shows_no_bool_type_beside_flags(command):
    result = igx(*command, "--help")
    assert result.exit_code == 0, result.output
    assert "<bool>" not in result.output
    assert "--help" in result.output
