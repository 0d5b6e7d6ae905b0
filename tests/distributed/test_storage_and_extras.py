"""`--storage` with the local executor, `IGX_STORAGE`, and the one-line hints for missing extras."""

from __future__ import annotations

import sys
from pathlib import Path

from clitools import igx, igx_json
from igx.runs import paths
from igx.runs.registry import Registry

TINY = ["--algo", "ppo", "--env", "example_1", "--frames", "4096", "--eval-every", "2048",
        "--set", "eval_episodes=32"]


def test_igx_storage_overrides_where_run_directories_live(tmp_path, monkeypatch):
    monkeypatch.setenv("IGX_HOME", str(tmp_path / "home"))
    monkeypatch.delenv("IGX_STORAGE", raising=False)
    assert paths.run_dir("abcd1234") == tmp_path / "home" / "runs" / "abcd1234"
    monkeypatch.setenv("IGX_STORAGE", str(tmp_path / "shared"))
    assert paths.storage_root() == tmp_path / "shared"
    assert paths.run_dir("abcd1234") == tmp_path / "shared" / "abcd1234"


def test_local_workers_write_under_storage_and_resume_refuses_another_one(igx_home, tmp_path, monkeypatch):
    monkeypatch.delenv("IGX_STORAGE", raising=False)
    storage = tmp_path / "shared"
    assert igx("run", *TINY, "--jobs", "1", "--storage", str(storage)).exit_code == 0
    run = igx_json("ls", "--json")[0]
    shown = igx_json("show", run["id"], "--json")
    assert Path(shown["checkpoint"]).parent == storage / run["id"]
    assert Path(shown["log_path"]) == storage / run["id"] / "log.txt"
    assert not (igx_home / "runs").exists()
    with Registry() as registry:  # as if it had been stopped at its last checkpoint
        registry.set_status(run["id"], "interrupted")
    refused = igx("resume", run["id"])  # without --storage its checkpoints would not be found
    assert refused.exit_code == 2
    assert f"pass --storage {storage}" in refused.output
    resumed = igx("resume", run["id"], "--storage", str(storage), "--jobs", "1")
    assert resumed.exit_code == 0, resumed.output
    assert igx_json("show", run["id"], "--json")["evaluations"] == shown["evaluations"]


def test_ray_options_need_the_ray_executor(igx_home):
    for option in (["--ray-address", "auto"], ["--cpus-per-run", "2"]):
        result = igx("run", *TINY, *option)
        assert result.exit_code == 2 and f"{option[0]} applies to --executor ray only" in result.output
    assert igx("run", *TINY, "--executor", "ray", "--cpus-per-run", "0").exit_code == 2
    assert not (igx_home / "registry.db").exists()  # refused before anything was queued


def test_gpus_per_run_is_refused_with_the_reason_and_not_offered_in_help(igx_home):
    """No training code path runs on a GPU: the option must not suggest GPU training."""
    for executor in (["--executor", "local"], ["--executor", "ray"]):
        for command in ("run", "resume"):
            args = (command, *TINY) if command == "run" else (command,)
            result = igx(*args, *executor, "--gpus-per-run", "1")
            assert result.exit_code == 2, result.output
            assert "--gpus-per-run is refused: igx trains on CPUs only" in result.output
            assert "Traceback" not in result.output
    for command in ("run", "resume"):
        assert "--gpus-per-run" not in igx(command, "--help").output
    assert not (igx_home / "registry.db").exists()  # refused before anything was queued


def test_without_ray_the_command_says_what_to_install(igx_home, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now fails as if not installed
    result = igx("run", *TINY, "--executor", "ray")
    assert result.exit_code == 2
    assert "--executor ray needs Ray: pip install 'igx[ray]'" in result.output
    assert not (igx_home / "registry.db").exists()


def test_a_postgresql_url_without_psycopg_says_what_to_install(igx_home, monkeypatch):
    monkeypatch.setitem(sys.modules, "psycopg", None)
    monkeypatch.setenv("IGX_DATABASE_URL", "postgresql://igx@127.0.0.1:9/igx")
    result = igx("ls")
    assert result.exit_code == 2
    assert "needs the PostgreSQL driver psycopg: pip install 'igx[postgres]'" in result.output
