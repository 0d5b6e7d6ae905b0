"""What `igx run` and `igx resume` answer for: every run they were asked for, including those a
worker of another command holds (waited for), stalled ones (reported, taken over with --stalled),
and those they never started (cancelled, never left queued); options checked before any write."""

import dataclasses
import io
import os
import signal
import subprocess
import sys

import pytest
from rich.console import Console

from clitools import igx, igx_json
from exact_resume import enqueue, start_worker, wait_for
from igx.cli.live import Progress, fetch, styled
from igx.errors import ConfigError
from igx.runs.liveness import process_start_time
from igx.runs.records import NewRun, WorkerIdentity
from igx.runs.registry import Registry

# Long enough that the other command's worker is still training while two `igx run`s start.
LONG_FRAMES = 65536
LONG = dict(algo="ppo", env="late_explore", family="minigrid",
            overrides={"frames": LONG_FRAMES, "eval_every": 32768, "eval_episodes": 16})
SMALL = dict(algo="ppo", env="example_1", family="graph",
             overrides={"frames": 2048, "eval_every": 2048, "eval_episodes": 16})


def run_args(sweep: dict, *extra: str) -> list[str]:
    """The `igx run` arguments of `sweep`: the same group as `enqueue` makes from its overrides."""
    o = sweep["overrides"]
    return ["run", "--algo", sweep["algo"], "--env", sweep["env"], "--frames", str(o["frames"]),
            "--eval-every", str(o["eval_every"]), "--eval-episodes", str(o["eval_episodes"]), "--jobs", "1", *extra]


def queue_one(home, sweep: dict) -> tuple[Registry, str]:
    return enqueue(home, sweep["algo"], sweep["env"], sweep["family"], 0, sweep["overrides"])


def start_cli(home, log, *args) -> subprocess.Popen:
    env = dict(os.environ, IGX_HOME=str(home), PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    env.pop("IGX_DATABASE_URL", None)
    with open(log, "wb") as err:
        return subprocess.Popen([sys.executable, "-m", "igx", *args], env=env, stdout=subprocess.DEVNULL,
                                stderr=err, stdin=subprocess.DEVNULL, start_new_session=True)


def says(log, text: str) -> bool:
    return text in log.read_text(errors="replace")


@pytest.fixture
def other_command(igx_home):
    """A real worker, started outside any `igx run` here, training the LONG sweep's only run."""
    registry, run_id = queue_one(igx_home, LONG)
    worker = start_worker(igx_home, run_id)
    try:
        wait_for(lambda: registry.get(run_id).status == "running", timeout=120)
        yield registry, run_id, worker
    finally:
        if worker.poll() is None:
            worker.kill()
        worker.communicate()
        registry.close()


def test_run_waits_for_the_run_another_command_trains(igx_home, tmp_path, other_command):
    registry, run_id, worker = other_command
    # Ctrl-C while only waiting: 130, and the other command's run is not touched
    first = start_cli(igx_home, tmp_path / "first.log", *run_args(LONG))
    wait_for(lambda: says(tmp_path / "first.log", "waiting for it"), timeout=60)
    first.send_signal(signal.SIGINT)
    assert first.wait(timeout=60) == 130, (tmp_path / "first.log").read_text()
    held = registry.get(run_id)
    assert held.status == "running" and not held.stop_requested and worker.poll() is None

    second = start_cli(igx_home, tmp_path / "second.log", *run_args(LONG))
    wait_for(lambda: says(tmp_path / "second.log", "waiting for it"), timeout=60)
    code = second.wait(timeout=300)
    assert registry.get(run_id).status == "finished"  # it did not end before the other worker did
    log = (tmp_path / "second.log").read_text()
    assert code == 0, log
    assert any(run_id in line and "finished" in line for line in log.splitlines())  # shown in its table
    assert worker.wait(timeout=60) == 0


def test_waiting_run_exits_1_at_once_when_the_other_worker_is_killed(igx_home, tmp_path, other_command):
    registry, run_id, worker = other_command
    waiter = start_cli(igx_home, tmp_path / "waiter.log", *run_args(LONG))
    wait_for(lambda: says(tmp_path / "waiter.log", "waiting for it"), timeout=60)
    worker.kill()
    worker.wait()
    # a hang guard below the 60 s heartbeat rule: a dead owner on this host is lost at once
    code = waiter.wait(timeout=45)
    log = (tmp_path / "waiter.log").read_text()
    assert code == 1, log
    assert "was lost" in log and f"igx resume {run_id}" in log
    assert registry.get(run_id).status == "lost"


@pytest.fixture
def stuck_owner(igx_home, monkeypatch):
    """The SMALL sweep's run claimed by a live process that never moves (a worker deadlocked or
    stopped), with a stall limit of one second."""
    monkeypatch.setenv("IGX_STALLED_AFTER", "1")
    registry, run_id = queue_one(igx_home, SMALL)
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
    try:
        started = wait_for(lambda: process_start_time(sleeper.pid))
        owner = dataclasses.replace(WorkerIdentity.current(), pid=sleeper.pid, pid_start_time=started)
        assert [r.id for r in registry.claim(owner, run_ids=[run_id])] == [run_id]
        wait_for(lambda: registry.get(run_id).status == "stalled", timeout=30)
        yield registry, run_id
    finally:
        sleeper.kill()
        sleeper.wait()
        registry.close()


def test_stalled_run_is_reported_left_alone_and_taken_over_with_resume_stalled(igx_home, stuck_owner):
    registry, run_id = stuck_owner
    ran = igx(*run_args(SMALL))
    assert ran.exit_code == 1, ran.output
    assert "is stalled" in ran.output and f"igx resume --stalled {run_id}" in ran.output
    plain = igx("resume")
    assert plain.exit_code == 0, plain.output
    assert "stalled run(s) left alone" in plain.output and run_id in plain.output and "--stalled" in plain.output
    assert registry.get(run_id).status == "stalled"
    taken = igx("resume", "--stalled")
    assert taken.exit_code == 0, taken.output
    assert "taken over from its stuck worker" in taken.output
    assert registry.get(run_id).status == "finished"


def test_unusable_storage_is_refused_before_anything_is_queued(igx_home):
    result = igx(*run_args(SMALL), "--storage", "/proc/igx-storage")
    assert result.exit_code == 2 and "--storage /proc/igx-storage" in result.output
    assert igx_json("ls", "--json") == []
    with Registry() as registry:
        run = registry.add_runs([NewRun("g", "ppo", "example_1", 0, 2048, {"seed": 0})])[0]
        registry.set_status(run.id, "interrupted")
    result = igx("resume", "--storage", "/proc/igx-storage")
    assert result.exit_code == 2 and "--storage /proc/igx-storage" in result.output
    assert [r["status"] for r in igx_json("ls", "--json")] == ["interrupted"]


def test_sigint_leaves_no_run_queued_and_resume_finishes_every_run(igx_home, tmp_path):
    args = run_args({**SMALL, "overrides": {**SMALL["overrides"], "frames": 8192}}, "--seeds", "3", "--batch-seeds", "1")
    cli = start_cli(igx_home, tmp_path / "run.log", *args)
    wait_for(lambda: any(r["status"] == "running" for r in igx_json("ls", "--json")), timeout=120)
    cli.send_signal(signal.SIGINT)
    assert cli.wait(timeout=120) == 130, (tmp_path / "run.log").read_text()
    statuses = sorted(r["status"] for r in igx_json("ls", "--json"))
    assert len(statuses) == 3 and "queued" not in statuses, statuses
    assert "never started are now interrupted" in (tmp_path / "run.log").read_text()
    resumed = igx("resume")
    assert resumed.exit_code == 0, resumed.output
    assert [r["status"] for r in igx_json("ls", "--json")] == ["finished"] * 3


def test_workers_that_cannot_start_leave_no_run_queued(igx_home, monkeypatch):
    from igx.runs.executor import LocalExecutor

    def refuse(*_args):
        raise ConfigError("workers cannot start here")

    monkeypatch.setattr(LocalExecutor, "start", refuse)
    result = igx(*run_args(SMALL, "--seeds", "2"))
    assert result.exit_code == 2 and "workers cannot start here" in result.output
    assert [r["status"] for r in igx_json("ls", "--json")] == ["interrupted", "interrupted"]


def test_resume_with_no_ids_starts_queued_runs_no_command_started(igx_home):
    registry, run_id = queue_one(igx_home, SMALL)  # queued, and no command behind it
    registry.close()
    result = igx("resume")
    assert result.exit_code == 0, result.output
    assert "1 queued runs: started here" in result.output
    assert igx_json("show", run_id, "--json")["status"] == "finished"


@pytest.mark.parametrize("args, fragment", [
    # with an unusable --storage too: were the bound not checked first, the runs would be queued
    # and then refused (a quick failure here), not trained; 10**12 would exhaust memory building rows
    (("--seeds", "10001", "--storage", "/proc/igx-storage"), "--seeds must be at most 10000 (valid: 1..10000)"),
    (("--jobs", "100000"), "--jobs must be at most 1024 (valid: 1..1024)"),
    (("--batch-seeds", "10001"), "--batch-seeds must be at most 10000"),
    (("--threads-per-run", "4096"), "--threads-per-run must be at most 1024"),
    (("--jobs", "0"), "--jobs must be at least 1 (valid: 1..1024)"),
])
def test_counts_out_of_range_are_one_line_errors(igx_home, args, fragment):
    commands = [run_args(SMALL, *args)] + ([["resume", *args]] if args[0] != "--seeds" else [])
    for command in commands:
        result = igx(*command)
        assert result.exit_code == 2 and fragment in result.output, result.output
        assert "Traceback" not in result.output
    assert not (igx_home / "registry.db").exists()


def test_live_table_prints_registry_strings_literally(igx_home):
    with Registry() as registry:
        odd = registry.add_runs([NewRun("g[red]", "[bold]algo", "[red]room[/x]", 0, 2048, {"seed": 0})])[0]
        registry.set_status(odd.id, "finished")
        console = Console(file=io.StringIO(), record=True, width=200, force_terminal=True, color_system="standard")
        console.print(Progress([odd.id]).table(fetch(registry, [odd.id])))
    text = console.export_text(clear=False)
    assert "[red]room[/x]__[bold]algo__s0" in text and "finished" in text
    assert styled("finished") == "[green]finished[/green]"  # the colour is kept
    assert "\x1b[32m" in console.export_text(styles=True)  # ... and rendered
