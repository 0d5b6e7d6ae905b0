"""Polite stops: SIGINT/SIGTERM to `igx run` and `igx stop` checkpoint, leave the run interrupted,
exit 130/143; re-running the same command resumes it to the end."""

import os
import signal
import subprocess
import sys

import pytest

from clitools import igx, igx_json
from exact_resume import wait_for

RUN = ["run", "--algo", "ppo", "--env", "late_explore", "--frames", "65536", "--eval-every", "8192",
       "--set", "eval_episodes=32", "--jobs", "1"]


def start_cli(home, *args):
    env = dict(os.environ, IGX_HOME=str(home), PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    env.pop("IGX_DATABASE_URL", None)
    return subprocess.Popen([sys.executable, "-m", "igx", *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)


def running_with_progress():
    runs = igx_json("ls", "--json")
    return runs and runs[0]["status"] == "running" and runs[0]["frames"] > 0 and runs[0]


# SIGINT runs with -m slow: the default suite keeps SIGTERM here and SIGINT in test_run_outcomes.py
@pytest.mark.parametrize("signum, code", [pytest.param(signal.SIGINT, 130, marks=pytest.mark.slow),
                                          (signal.SIGTERM, 143)])
def test_signal_to_igx_run_checkpoints_and_interrupts(igx_home, signum, code):
    cli = start_cli(igx_home, *RUN)
    wait_for(running_with_progress, timeout=120)
    cli.send_signal(signum)  # only the CLI: it must forward the signal to its workers
    _, err = cli.communicate(timeout=120)
    assert cli.returncode == code, err.decode()
    run = igx_json("ls", "--json")[0]
    assert run["status"] == "interrupted"
    shown = igx_json("show", run["id"], "--json")
    assert shown["checkpoint"] and f"{run['frames']:012d}" in shown["checkpoint"]
    resumed = start_cli(igx_home, *RUN)
    _, err = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, err.decode()
    assert "resuming from its last checkpoint" in err.decode()
    final = igx_json("show", run["id"], "--json")
    assert final["status"] == "finished" and final["attempts"] == 2
    assert [e["frames"] for e in final["evaluations"]] == list(range(0, 65537, 8192))


def test_igx_stop_interrupts_a_running_run(igx_home):
    cli = start_cli(igx_home, *RUN)
    run = wait_for(running_with_progress, timeout=120)
    result = igx("stop", run["id"][:5])
    assert result.exit_code == 0 and "stop requested" in result.output
    _, err = cli.communicate(timeout=120)
    assert cli.returncode == 130, err.decode()
    assert igx_json("ls", "--json")[0]["status"] == "interrupted"
