"""`igx algos` and `igx envs` as a user types them; the algorithm table's JSON is a golden file."""

import json
import os
import subprocess
import sys
from pathlib import Path

from clitools import igx, igx_json

GOLDEN = Path(__file__).resolve().parents[1] / "agents" / "golden" / "algos.json"


def test_algos_json_matches_the_golden_file():
    # The table is the documentation: a change to it must be deliberate (regenerate the file with
    # `igx algos --json > tests/agents/golden/algos.json` and review the diff).
    assert igx_json("algos", "--json") == json.loads(GOLDEN.read_text())


def test_the_figure_and_the_algorithm_table_name_every_algorithm_alike():
    """One table of names (igx/algorithms.py) for what `igx algos` prints and Figure 2 draws."""
    from igx.algorithms import ALGORITHM_NAMES
    from igx.report import grid

    rows = igx_json("algos", "--json")
    assert [r["id"] for r in rows] == [name.id for name in ALGORITHM_NAMES]
    shown = {r["id"]: (r["paper_name"], r["in_figure2"]) for r in rows}
    assert {algo: (grid.algorithm_style(algo).paper_name, grid.algorithm_style(algo).in_grid) for algo in shown} == shown
    assert grid.grid_algorithm_ids() == [r["id"] for r in rows if r["in_figure2"]]
    assert (shown["ppo"], shown["elf"]) == (("PPO", True), ("ELF", True))


def test_algos_table_lists_every_algorithm_with_its_terms():
    out = igx("algos").stdout
    for name in ("ppo", "teacher_distill", "elf", "advisor", "teacher_distill_ppo", "cosil", "follower", "explorer",
                 "peer_value_shaping", "shaping_coef=2", "advisor_imitation"):
        assert name in out


def test_envs_json_has_the_documented_keys():
    rows = igx_json("envs", "--json")
    assert [r["id"] for r in rows][:8] == ["single_branch", "backtrack_1", "backtrack_2", "early_explore_1",
                                           "early_explore_2", "early_explore_3", "late_explore", "open"]
    for row in rows:
        assert {"id", "paper_name", "gym_id", "family", "max_steps", "v_expert", "v_agent_optimal", "gap"} <= set(row)
    late = next(r for r in rows if r["id"] == "late_explore")
    assert abs(late["v_expert"] - 0.95) < 0.003 and late["v_agent_optimal"] <= late["v_expert"]


def test_envs_show_writes_a_picture(igx_home, tmp_path):
    target = tmp_path / "late.png"
    result = igx("envs", "show", "late_explore", "--out", str(target))
    assert result.exit_code == 0 and "#########" in result.stdout and target.stat().st_size > 1000
    bad = igx("envs", "show", "late_explor")
    assert bad.exit_code == 2 and "late_explore" in bad.output


def test_listing_commands_never_import_torch(igx_home):
    probe = ("import sys\nfrom typer.testing import CliRunner\nfrom igx.cli import app\n"
             "for args in (['ls'], ['info'], ['algos'], ['envs'], ['ls', '--json']):\n"
             "    result = CliRunner().invoke(app, args)\n"
             "    assert result.exit_code == 0, (args, result.output)\n"
             "assert 'torch' not in sys.modules, 'torch was imported'\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    subprocess.run([sys.executable, "-c", probe], check=True, env=env)
