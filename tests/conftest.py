"""Shared fixtures: every test gets its own IGX_HOME (a temp directory) and registry file."""

import os

import pytest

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
