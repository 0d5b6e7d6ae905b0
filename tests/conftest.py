"""Shared fixtures: every test gets its own IGX_HOME (a temp directory) and registry file."""

import os

import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # headless rendering for gymnasium's checker


@pytest.fixture
def igx_home(tmp_path, monkeypatch):
    home = tmp_path / "igx-home"
    monkeypatch.setenv("IGX_HOME", str(home))
    monkeypatch.delenv("IGX_DATABASE_URL", raising=False)
    return home
