"""Registries for the export tests (one IGX_HOME each) and the packages needed (the PostgreSQL
server is tests/conftest.py's).

Missing export packages fail these tests with what to install; they never skip (a skip would
hide a regression). Runs of known content are written by runs_data.py.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from igx.runs.registry import Registry


@pytest.fixture
def homes(tmp_path, monkeypatch):
    """`homes.use(name)` points IGX_HOME at tmp/<name> (the CLI's registry from then on) and
    returns that registry opened; `homes.open(name)` opens one without switching."""
    monkeypatch.delenv("IGX_DATABASE_URL", raising=False)
    monkeypatch.delenv("IGX_STORAGE", raising=False)

    class Homes:
        opened: list[Registry] = []

        def path(self, name: str) -> Path:
            return tmp_path / name

        def open(self, name: str) -> Registry:
            (tmp_path / name).mkdir(exist_ok=True)
            registry = Registry(f"sqlite:///{tmp_path / name / 'registry.db'}")
            self.opened.append(registry)
            return registry

        def use(self, name: str) -> Registry:
            monkeypatch.setenv("IGX_HOME", str(tmp_path / name))
            return self.open(name)

    homes = Homes()
    yield homes
    for registry in homes.opened:
        registry.close()
