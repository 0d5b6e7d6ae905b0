"""Shared fixtures: every test gets its own IGX_HOME (a temp directory) and registry file; the
tests that need PostgreSQL share one throwaway server per session (tests/distributed/pgserver.py)."""

import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / "distributed"))  # pgserver, in spawned children too

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # headless rendering for gymnasium's checker
os.environ.setdefault("OMP_NUM_THREADS", "1")  # like the workers: one thread, no oversubscription


def pytest_configure(config):
    try:
        import torch
    except ImportError:
        return
    torch.set_num_threads(1)
    torch.set_flush_denormal(True)  # as the workers do (igx/runs/worker.py)


@pytest.fixture
def igx_home(tmp_path, monkeypatch):
    home = tmp_path / "igx-home"
    monkeypatch.setenv("IGX_HOME", str(home))
    monkeypatch.delenv("IGX_DATABASE_URL", raising=False)
    return home


@pytest.fixture(scope="session")
def postgres_server():
    """A real PostgreSQL server on loopback for this test session. Missing pieces fail the test
    with what to install; they never skip (a skip would hide a regression)."""
    from pgserver import INSTALL_HINT, PostgresServer, server_binaries, server_user

    try:
        import psycopg  # noqa: F401
    except ImportError:
        pytest.fail("psycopg is not installed: pip install '.[postgres]' (the PostgreSQL tests need it)",
                    pytrace=False)
    binaries = server_binaries()
    if binaries is None:
        pytest.fail(f"no PostgreSQL server binaries found: {INSTALL_HINT}", pytrace=False)
    server = PostgresServer(binaries, server_user()).start()
    yield server
    server.stop()


@pytest.fixture
def pg_url(postgres_server):
    """A fresh, empty PostgreSQL database for one test."""
    return postgres_server.new_database()
