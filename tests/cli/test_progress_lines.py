"""Progress where no one watches a terminal: with stderr redirected (nohup, slurm), `igx run` prints
one plain line per run every --progress-every / $IGX_PROGRESS_EVERY seconds (0: none); and the
live table of a terminal fits 80 columns, every header shown, no run name cut."""

import io
import os
import re
import subprocess
import sys

import pytest
from rich.console import Console

from clitools import igx, igx_json
from igx.cli.live import Progress, fetch
from igx.runs.records import NewRun
from igx.runs.registry import Registry

RUN = ("run", "--algo", "ppo", "--env", "example_1", "--frames", "16384", "--eval-every", "8192",
       "--eval-episodes", "8", "--jobs", "1")
LINE = re.compile(r"^example_1__ppo__s0 (\d+)/16384 (queued|running|finished) (-|\d+\.\d{3})$")


def progress_lines(text: str) -> list[re.Match]:
    return [m for m in map(LINE.match, text.splitlines()) if m]


def test_a_redirected_igx_run_prints_plain_progress_lines(igx_home, tmp_path):
    env = dict(os.environ, IGX_HOME=str(igx_home), IGX_PROGRESS_EVERY="0.3",
               PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    with open(tmp_path / "stderr.txt", "wb") as stderr:  # as `nohup igx run ... 2> file` does
        done = subprocess.run([sys.executable, "-m", "igx", *RUN], env=env, stdout=subprocess.DEVNULL,
                              stderr=stderr, stdin=subprocess.DEVNULL, timeout=300)
    text = (tmp_path / "stderr.txt").read_text()
    assert done.returncode == 0, text
    lines = progress_lines(text)
    assert any(m[2] == "running" for m in lines), text
    assert [int(m[1]) for m in lines] == sorted(int(m[1]) for m in lines)  # frames only move forward
    assert "finished" in text.splitlines()[-1], text  # the final table, as on a terminal
    assert "\x1b[" not in text  # plain text: no cursor movement or colour in a log file


def test_progress_every_0_prints_none_and_bad_intervals_are_refused(igx_home, monkeypatch):
    quiet = igx(*RUN, "--progress-every", "0")  # CliRunner's stderr is no terminal either
    assert quiet.exit_code == 0, quiet.output
    assert progress_lines(quiet.stderr) == []
    assert [r["status"] for r in igx_json("ls", "--json")] == ["finished"]
    for args, env, fragment in ((("--progress-every", "-1"), None, "--progress-every must lie in 0..604800"),
                                ((), "soon", "IGX_PROGRESS_EVERY must be a number of seconds"),
                                ((), "nan", "IGX_PROGRESS_EVERY must lie in")):
        if env is not None:
            monkeypatch.setenv("IGX_PROGRESS_EVERY", env)
        result = igx(*RUN, "--seeds", "2", *args)
        errors = [line for line in result.stderr.splitlines() if line.startswith("error: ")]
        assert result.exit_code == 2 and len(errors) == 1 and fragment in errors[0], result.output
        assert len(igx_json("ls", "--json")) == 1  # seed 1 was not queued
    monkeypatch.delenv("IGX_PROGRESS_EVERY")
    resumed = igx("resume", "--progress-every", "-1")
    assert resumed.exit_code == 2 and "--progress-every must lie in" in resumed.stderr, resumed.output


def test_the_live_table_fits_80_columns_without_cutting_a_name(igx_home):
    names = [("early_explore_1", "on_policy_distill_r", 9999), ("monster_room_2", "teacher_distill_ppo", 12),
             ("open", "ppo", 0)]
    with Registry() as registry:
        runs = registry.add_runs([NewRun(f"g{i}", algo, env, seed, 2**21, {"seed": seed})
                                  for i, (env, algo, seed) in enumerate(names)])
        registry.set_status(runs[0].id, "interrupted")
        console = Console(file=io.StringIO(), width=80, record=True)
        console.print(Progress([r.id for r in runs]).table(fetch(registry, [r.id for r in runs])))
    lines = console.export_text().splitlines()
    assert all(len(line) <= 80 for line in lines) and "…" not in "".join(lines)
    header = next(line for line in lines if line.startswith("id "))
    for column in ("id", "name", "status", "frames", "frames/s", "last eval", "ETA"):
        assert re.search(rf"(^|\s){re.escape(column)}(\s|$)", header), (column, header)
    start, end = header.index("name"), header.index("status")
    body = lines[lines.index(header) + 2:]
    folded, current = [], ""
    for line in body:  # a row's name continues on the lines below it, whose id cell is empty
        if line[:start].strip():
            folded.append(current)
            current = ""
        current += line[start:end].strip()
    folded.append(current)
    assert [name for name in folded if name] == [r.name for r in runs]
