"""The names a person types: shell completion of algorithm ids, environment ids, run ids and group
hashes (from a real registry, and through the shell's completion hook), and what an unknown or
out-of-range name is told (a nearest name, each valid one once, the value that was wrong)."""

import pytest
from typer.testing import CliRunner

from clitools import igx
from igx.bench.registry_fill import add_run
from igx.cli import app
from igx.cli.choices import complete_algorithm, complete_environment, complete_group, complete_run_id
from igx.runs.registry import Registry


def completions(words: str) -> str:
    """What zsh is given for the command line `words` (the last word is being completed)."""
    env = {"_IGX_COMPLETE": "complete_zsh", "_TYPER_COMPLETE_ARGS": words}
    result = CliRunner().invoke(app, [], prog_name="igx", env=env)
    assert result.exit_code == 0, result.output
    return result.output


@pytest.fixture
def runs(igx_home):
    with Registry() as registry:
        made = [add_run(registry, env="example_1", algo="ppo", seed=seed, frames=[0], returns=[0.1],
                        group="ab12cd34ef56", status="queued") for seed in range(20)]
        made.append(add_run(registry, env="open", algo="elf", seed=0, frames=[0], returns=[0.1],
                            group="ab99cd34ef56", status="queued"))
    return made


def test_algorithms_complete_by_id_and_alias():
    from igx.agents import spec

    assert set(spec.algorithm_ids()) <= {name for name, _ in complete_algorithm("")}
    assert complete_algorithm("pp") == [("ppo", spec.get_algorithm("ppo").paper_name)]
    names = [name for name, _ in complete_algorithm("teacher")]
    assert names == ["teacher_distill", "teacher_distill_ppo"]
    assert [name for name, _ in complete_algorithm("bc")] == ["bc", "bc_then_ppo"]  # aliases igx accepts
    assert complete_algorithm("zz") == []


def test_environments_complete_by_id():
    assert complete_environment("late") == [("late_explore", "Late Explore")]
    assert [name for name, _ in complete_environment("monster")] == ["monster_room_1", "monster_room_2"]
    assert len(complete_environment("")) == 14


def test_run_ids_and_groups_complete_from_the_registry(runs):
    ids = {run.id: run.name for run in runs}
    for prefix in {run.id[:1] for run in runs}:
        expected = {run_id: name for run_id, name in ids.items() if run_id.startswith(prefix)}
        assert dict(complete_run_id(prefix)) == expected
    one = runs[3]
    assert complete_run_id(one.id[:8]) == [(one.id, one.name)]
    assert complete_run_id("xyz") == []  # not hex: no id starts so
    assert complete_group("ab") == [("ab12cd34ef56", "example_1 ppo"), ("ab99cd34ef56", "open elf")]
    assert complete_group("ab9") == [("ab99cd34ef56", "open elf")]


def test_the_shell_hook_offers_the_candidates(runs):
    one = runs[0]
    assert f'"{one.id}":"{one.name}"' in completions(f"igx show {one.id[:6]}")
    assert f'"{one.id}"' in completions(f"igx tag {one.id[:6]}")
    assert '"late_explore":"Late Explore"' in completions("igx ls --env late")
    assert '"elf":"' in completions("igx compare --algo el")
    assert '"monster_room_2"' in completions("igx envs show monster_room_")
    assert '"ab99cd34ef56"' in completions("igx ls --group ab9")


def test_completing_without_a_registry_offers_nothing_and_creates_none(igx_home):
    assert complete_run_id("a") == [] and complete_group("a") == []
    assert not igx_home.exists()


def test_compare_suggests_the_nearest_algorithm(igx_home):
    result = igx("compare", "--algo", "ppx")
    assert result.exit_code == 2 and "unknown algorithm 'ppx' (did you mean 'ppo'?)" in result.output


def test_compare_lists_each_environment_once(igx_home):
    result = igx("compare", "--env", "monster_rom_1")
    assert result.exit_code == 2 and "did you mean 'monster_room_1'?" in result.output
    assert result.output.count("monster_room_1") == 2  # the suggestion and the list of valid ids


def test_a_negative_eval_pool_is_named_as_such(igx_home):
    result = igx("run", "--algo", "ppo", "--env", "example_1", "--set", "eval_pool=-1")
    assert result.exit_code == 2
    assert "eval_pool must lie in [0, 1048576]" in result.output and "got -1" in result.output
    assert "multiple" not in result.output and "divides" not in result.output


@pytest.mark.parametrize("words, expected", [
    ("igx run --algo adv", "advisor"),
    ("igx run --env late_", "late_explore"),
    ("igx resume ", None), ("igx replay ", None), ("igx logs ", None), ("igx rm ", None),
])
def test_every_command_completes_its_names(runs, words, expected):
    """run's --algo/--env and the id arguments of resume, replay, logs and rm complete as ls's do."""
    offered = completions(words)
    assert (expected or runs[0].id) in offered, offered
