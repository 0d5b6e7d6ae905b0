"""Text from the registry and the environment is printed as it is: "[red]", "[/x]" or
"[bold]x[/bold]" in a run's error, its configuration or IGX_HOME is no Rich markup."""

from __future__ import annotations

import pytest

from clitools import igx
from igx.agents.config import resolve
from igx.runs.records import Evaluation, NewRun
from igx.runs.registry import Registry

MARKUP = ("[red]", "[/x]", "[bold]x[/bold]")
ERROR = "ValueError: [red] diverged [/x] at [bold]x[/bold]"


@pytest.fixture
def bracketed_home(tmp_path, monkeypatch):
    home = tmp_path / "runs[x]" / "[bold]home[/bold]"
    monkeypatch.setenv("IGX_HOME", str(home))
    monkeypatch.delenv("IGX_DATABASE_URL", raising=False)
    monkeypatch.delenv("IGX_STORAGE", raising=False)
    return home


def add_finished_runs(registry: Registry, env: str, points: list[int], note: str) -> list[str]:
    """Finished runs, seed by seed, whose configuration carries `note`: seed i has points[i]
    evaluations (unequal counts make `igx compare` cut them, with a "[group ...]" note)."""
    resolved = resolve("ppo", "example_1", "graph", {"frames": 8192})
    config = {**resolved.config, "note": note, "[red]key[/x]": "[bold]value[/bold]"}
    new = [NewRun(resolved.group + note, "ppo", env, seed, 8192, {**config, "seed": seed}) for seed in range(len(points))]
    ids = [run.id for run in registry.add_runs(new)]
    for run_id, count in zip(ids, points):
        registry.add_evaluations(run_id, [Evaluation(run_id, 2048 * (k + 1), 0.1 * k, 0.0, 3.0, 0.5, 16)
                                          for k in range(count)])
        registry.set_status(run_id, "finished", message="[red]done[/x]")
    return ids


def assert_literal(result, *texts: str) -> None:
    assert result.exit_code == 0, result.output
    for text in texts:
        assert text in result.output, (text, result.output)


def test_registry_and_environment_text_prints_literally(bracketed_home):
    with Registry() as registry:
        finished = add_finished_runs(registry, "example_1", [3, 2], "[bold]x[/bold]")
        odd_env = "[red]room[/x]"
        failed = registry.add_runs([NewRun("g[red]", "ppo", odd_env, 0, 8192, {"lr": "[red]", "x": "[/x]"})])[0].id
        registry.set_status(failed, "failed", error=ERROR)
    assert_literal(igx("info"), "runs[x]", "[bold]home[/bold]")
    assert_literal(igx("ls"), f"{odd_env}__ppo__s0", "example_1__ppo__s0")
    assert_literal(igx("show", failed), ERROR, f"{odd_env}__ppo__s0", "[red]", "[/x]", "group g[red]")
    assert_literal(igx("show", finished[0]), "[red]key[/x]", "[bold]value[/bold]", "[bold]x[/bold]", "[red]done[/x]")
    assert_literal(igx("compare"), "example_1")
    cut = igx("compare", "--csv")  # its notes go to stderr, through igx's notice
    assert_literal(cut, "every seed cut to the shortest common schedule")
    note = next(line for line in cut.stderr.splitlines() if "every seed cut" in line)
    assert "[group " in note and "\\[" not in note  # literally, without a stray escape
