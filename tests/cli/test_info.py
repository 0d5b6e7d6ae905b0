"""`igx info` names what a published figure needs beside it: versions, the igx commit, the machine."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

import igx as igx_package
from clitools import igx_json
from igx.cpu import bf16_units, cpu_flags

ROOT = Path(igx_package.__file__).resolve().parent.parent


def test_info_names_the_commit_and_the_machine(tmp_path, monkeypatch):
    monkeypatch.setenv("IGX_HOME", str(tmp_path / "home"))
    info = igx_json("info", "--json")
    if (ROOT / ".git").exists():
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True).stdout
        assert head.startswith(info["igx_commit"].removesuffix("+changes"))
        assert len(info["igx_commit"].removesuffix("+changes")) == 12
    else:
        assert info["igx_commit"] == "not a git checkout"
    assert info["cores_usable"] == len(os.sched_getaffinity(0))
    assert info["cpu"] and info["cpu"] != "unknown"
    assert ("AVX2" in info["vector_units"]) == ("avx2" in cpu_flags())
    assert info["bf16_units"] == (", ".join(bf16_units()) or "none (--precision bf16 would be emulated)")
    assert info["runs"] == 0


def test_info_never_loads_torch(tmp_path):
    """It answers in a fraction of a second: torch is not imported to tell the machine."""
    code = ("import sys; from typer.testing import CliRunner; from igx.cli import app; "
            "result = CliRunner().invoke(app, ['info']); assert result.exit_code == 0, result.output; "
            "print('torch' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, "IGX_HOME": str(tmp_path / "home")}, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "False"


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="no CPU affinity on this OS")
def test_the_default_worker_count_is_the_cores_this_process_may_use():
    """`--jobs` defaults to the cores of the process's CPU affinity (taskset, a cluster's CPU
    set), not the machine's: one single-thread worker a core."""
    code = "import os; os.sched_setaffinity(0, {0}); from igx.cli.run_options import default_jobs; print(default_jobs())"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() == "1"
    from igx.cli.run_options import default_jobs

    assert default_jobs() == len(os.sched_getaffinity(0))
