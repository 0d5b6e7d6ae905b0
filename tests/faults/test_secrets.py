"""The registry URL's password is printed nowhere: not by `igx info`, listings, runs, their logs or
error messages. A real PostgreSQL server (tests/distributed/pgserver.py, trust authentication, so
any password is accepted) serves a URL that carries one."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from clitools import igx


PASSWORD = "s3cret-Hq4vR8"
TINY_RUN = ("run", "--algo", "ppo", "--env", "example_1", "--frames", "2048", "--eval-every", "2048",
            "--set", "eval_episodes=16", "--jobs", "1")


@pytest.fixture
def secret_url(postgres_server, igx_home, monkeypatch) -> str:
    url = postgres_server.new_database().replace("://igx@", f"://igx:{PASSWORD}@")
    monkeypatch.setenv("IGX_DATABASE_URL", url)
    return url


def printed(result) -> str:
    return result.stdout + result.stderr


def files_under(folder: Path) -> list[Path]:
    return [path for path in folder.rglob("*") if path.is_file()]


def test_info_listings_runs_and_their_logs_never_show_the_password(secret_url, igx_home):
    info = igx("info")
    assert info.exit_code == 0, info.output
    assert "igx:***@127.0.0.1" in info.stdout
    as_json = igx("info", "--json")
    assert as_json.exit_code == 0 and json.loads(as_json.stdout)["database_url"].startswith("postgresql+psycopg://igx:***@")
    trained = igx(*TINY_RUN)
    assert trained.exit_code == 0, trained.output
    run_id = json.loads(igx("ls", "--json").stdout)[0]["id"]
    results = [info, as_json, trained] + [igx(*args) for args in (("ls",), ("ls", "--json"), ("ls", "-q"),
                                                                   ("show", run_id), ("show", run_id, "--json"))]
    for result in results:
        assert result.exit_code == 0, result.output
        assert PASSWORD not in printed(result)
    logs = files_under(igx_home)  # the workers' logs and the run's own log
    assert any(path.parent.name == "workers" for path in logs) and any(path.name == "log.txt" for path in logs)
    for path in logs:
        assert PASSWORD.encode() not in path.read_bytes(), path


def test_error_messages_never_show_the_password(secret_url, postgres_server, monkeypatch):
    unknown = igx("show", "zzzz")
    assert unknown.exit_code == 2 and PASSWORD not in printed(unknown)
    for url in (secret_url.rsplit("/", 1)[0] + "/no_such_database",  # the server refuses it
                f"postgresql://igx:{PASSWORD}@127.0.0.1:1/igx",  # nothing listens there
                f"postgresql://igx:{PASSWORD}@127.0.0.1:notaport/igx"):  # cannot be parsed
        monkeypatch.setenv("IGX_DATABASE_URL", url)
        for args in (("ls",), ("info",), TINY_RUN):
            result = igx(*args)
            assert PASSWORD not in printed(result), (url, args, printed(result))
            assert "igx:***@" in printed(result), (url, args, printed(result))
