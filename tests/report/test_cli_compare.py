"""`igx compare` and `igx replay` as a user types them, on registries filled through the public API
and on a real (tiny) trained run."""

import csv
import io
import json
import subprocess
import sys

import pytest
import typer
from typer.testing import CliRunner

from igx.bench.registry_fill import add_run
from igx.cli import guarded
from igx.cli.compare import compare_command
from igx.cli.replay import replay_command
from igx.runs.registry import Registry

FRAMES = [2048 * (i + 1) for i in range(10)]

# The lead wires these into igx.cli.app; here a small app of their own keeps the tests apart.
app = typer.Typer(pretty_exceptions_enable=False)
app.command("compare")(guarded(compare_command))
app.command("replay")(guarded(replay_command))


def igx(*args):
    return CliRunner().invoke(app, list(args), catch_exceptions=False)


def igx_json(*args):
    result = igx(*args, "--json")
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


@pytest.fixture
def filled(igx_home):
    with Registry() as registry:
        for seed in range(3):
            add_run(registry, env="late_explore", algo="ppo", seed=seed, frames=FRAMES,
                    returns=[0.1 * seed + 0.01 * i for i in range(10)])
            add_run(registry, env="late_explore", algo="elf", seed=seed, frames=FRAMES,
                    returns=[0.5 + 0.1 * seed + 0.02 * i for i in range(10)])
            add_run(registry, env="example_2", algo="elf", seed=seed, frames=FRAMES, returns=[0.9] * 10)
        yield registry


def test_table_json_has_cells_aggregates_and_improvements(filled):
    data = igx_json("compare", "--resamples", "300")
    cells = {(c["env"], c["algo"]): c for c in data["cells"]}
    assert set(cells) == {("late_explore", "ppo"), ("late_explore", "elf"), ("example_2", "elf")}
    elf = cells[("late_explore", "elf")]
    assert (elf["n_seeds"], elf["frames"], elf["points"]) == (3, FRAMES[-1], 10)
    assert elf["final_return"]["estimate"] == pytest.approx(0.5 + 0.1 + 0.18)  # last 1 of 10 points
    assert elf["auc"]["estimate"] == pytest.approx(0.5 + 0.1 + 0.09)
    assert elf["final_return"]["resamples"] == 0  # a t interval over seeds: no resampling
    assert [a["algo"] for a in data["aggregates"]] == ["ppo", "elf"]
    assert data["improvements"][0]["baseline"] == "ppo" and data["improvements"][0]["probability"]["estimate"] == 1.0
    assert {k: data["bootstrap"][k] for k in ("resamples", "seed", "level", "method")} == {
        "resamples": 300, "seed": 0, "level": 0.95,
        "method": "percentile interval, stratified bootstrap (runs resampled within each task)"}
    assert "Student t" in data["bootstrap"]["cell_method"]
    assert any("fewer seeds" in note for note in data["notes"])


def test_bootstrap_seed_is_reproducible_and_printed(filled):
    first = igx_json("compare", "--bootstrap-seed", "5", "--resamples", "200")
    again = igx_json("compare", "--bootstrap-seed", "5", "--resamples", "200")
    other = igx_json("compare", "--bootstrap-seed", "6", "--resamples", "200")
    assert first == again and first["aggregates"] != other["aggregates"]
    assert first["cells"] == other["cells"]  # per-cell t intervals draw nothing
    table = igx("compare", "--resamples", "200", "--bootstrap-seed", "5")
    assert table.exit_code == 0 and "200 resamples, seed 5" in table.stdout


def test_csv_markdown_and_latex(filled):
    rows = list(csv.DictReader(io.StringIO(igx("compare", "--csv", "--resamples", "100").stdout)))
    assert {r["table"] for r in rows} == {"cells", "aggregates", "improvements"}
    assert all(r["resamples"] == "100" and r["bootstrap_seed"] == "0" for r in rows if r["table"] != "cells")
    assert all(r["resamples"] == "0" for r in rows if r["table"] == "cells")
    markdown = igx("compare", "--markdown", "--algo", "elf").stdout
    assert "| late_explore | ELF | 3 | 20480 |" in markdown and "PPO" not in markdown
    assert "2000 resamples, seed 0" in markdown and "- fewer seeds" in markdown
    latex = igx("compare", "--latex", "--env", "igx/LateExplore-v0").stdout
    assert r"\begin{tabular}" in latex and r"late\_explore" in latex and "example" not in latex


def test_figure_prints_paths_and_the_run_lines_for_gaps(filled, igx_home):
    result = igx("compare", "--figure", "2", "--resamples", "100")
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert lines[:2] == [str(igx_home / "figures" / "figure2.png"), str(igx_home / "figures" / "figure2.pdf")]
    assert (igx_home / "figures" / "figure2.pdf").exists()
    assert "igx run --algo ppo --env open --seeds 10" in lines
    assert "igx run --algo elf --env late_explore --seeds 10  # elf: not in this build yet" not in lines
    assert any(line.startswith("igx run --algo advisor --env late_explore --seeds 10") for line in lines)
    data = igx_json("compare", "--figure", "2", "--band", "std", "--out", str(igx_home / "f.png"))
    assert data["paths"] == [str(igx_home / "f.png"), str(igx_home / "f.pdf")] and data["band"] == "std"


def test_claims_json_and_table(filled):
    data = igx_json("compare", "--claims", "--resamples", "200")
    verdicts = {c["id"]: c["verdict"] for c in data["claims"]}
    assert verdicts["G1"] == "supported" and verdicts["S1"] == "insufficient evidence"
    assert verdicts["M9"] == "insufficient evidence"  # 3 seeds x 20480 frames: far below 2^19
    table = igx("compare", "--claims")
    assert table.exit_code == 0
    lines = table.stdout.splitlines()
    assert "igx run --algo elf --env late_explore --seeds 3 --frames 1048576" in lines  # one per line
    assert "igx run --algo teacher_distill --env example_1 --seeds 3 --frames 131072" in lines
    markdown = igx("compare", "--claims", "--markdown").stdout
    assert "```bash\n# igx run lines" in markdown
    latex = igx("compare", "--claims", "--latex")
    assert "# igx run lines" not in latex.stdout and "igx run --algo elf --env late_explore" in latex.stderr


@pytest.mark.parametrize("args, fragment", [
    (("--figure", "3"), "Figure 2 only"),
    (("--figure", "2", "--claims"), "choose one"),
    (("--json", "--csv"), "choose one output format"),
    (("--env", "late_explor"), "late_explore"),
    (("--algo", "elx"), "unknown algorithm 'elx'"),
    (("--band", "iqr"), "--band"),
    (("--resamples", "0"), "--resamples must be at least 1"),
    (("--claims", "--min-seeds", "1"), "--min-seeds must be at least 2"),
    (("--claims", "--min-frames-fraction", "1.5"), "--min-frames-fraction must lie in [0, 1]"),
])
def test_bad_options_are_one_line_errors(filled, args, fragment):
    result = igx("compare", *args)
    assert result.exit_code == 2 and fragment in result.output and "Traceback" not in result.output


def test_mismatched_schedules_are_refused(igx_home):
    with Registry() as registry:
        add_run(registry, env="open", algo="ppo", seed=0, frames=FRAMES, returns=[0.1] * 10)
        add_run(registry, env="open", algo="ppo", seed=1, frames=[f + 1 for f in FRAMES], returns=[0.1] * 10)
    result = igx("compare")
    assert result.exit_code == 2 and "different frames" in result.output


def test_report_modules_never_import_torch(igx_home):
    code = ("import sys, typer\n"
            "import igx.report.pipeline, igx.report.claim_tables, igx.bench.registry_fill, igx.cli.compare\n"
            "from typer.testing import CliRunner\n"
            "app = typer.Typer(); app.command('compare')(igx.cli.compare.compare_command); app.command('x')(lambda: None)\n"
            "result = CliRunner().invoke(app, ['compare', '--figure', '2', '--resamples', '10'])\n"
            "assert result.exit_code == 0, result.output\n"
            "assert 'torch' not in sys.modules, 'torch was imported'\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def test_a_real_tiny_run_compares_draws_and_replays(igx_home, tmp_path):
    from igx.cli import app as main_app

    trained = CliRunner().invoke(main_app, ["run", "--algo", "ppo", "--env", "example_1", "--frames", "4096",
                                            "--eval-every", "2048", "--set", "eval_episodes=32", "--jobs", "1"])
    assert trained.exit_code == 0, trained.output
    cell = igx_json("compare")["cells"][0]
    assert (cell["env"], cell["algo"], cell["frames"], cell["points"], cell["n_seeds"]) == ("example_1", "ppo", 4096, 3, 1)  # 0, 2048, 4096
    figure = igx("compare", "--figure", "2", "--env", "example_1", "--out", str(tmp_path / "one"))
    assert figure.exit_code == 0 and (tmp_path / "one.png").exists()
    gif = tmp_path / "replay.gif"
    replayed = igx("replay", cell["run_ids"][0][:6], "--episodes", "2", "--out", str(gif))
    assert replayed.exit_code == 0, replayed.output
    from PIL import Image

    with Image.open(gif) as image:
        assert image.n_frames >= 4  # at least one step and one end frame per episode
    assert igx("replay", "ffffffff").exit_code == 2


def test_replay_of_a_run_without_checkpoint_is_a_one_line_error(igx_home):
    with Registry() as registry:
        run = add_run(registry, env="example_1", algo="ppo", seed=0, frames=[], returns=[], status="queued")
    result = igx("replay", run.id)
    assert result.exit_code == 2 and "has no checkpoint yet" in result.output
