"""Where igx keeps its data: `IGX_HOME` (registry.db, runs/<id>/) and the registry URL.

Run directories live under `$IGX_STORAGE` when it is set (`igx run --storage PATH` sets it for the
workers it starts): with Ray it must be a path every node sees. Otherwise under `<igx_home>/runs`.

Resolving a path never touches the disk; only `ensure_dir` (used when something must be created)
does, so that reading an existing read-only registry works from an unwritable directory.
"""

from __future__ import annotations

import os
from pathlib import Path

from igx.errors import ConfigError

HOME_ENV = "IGX_HOME"
DATABASE_URL_ENV = "IGX_DATABASE_URL"
STORAGE_ENV = "IGX_STORAGE"
DEFAULT_HOME = "igx-runs"  # in the working directory, like MLflow's ./mlruns
REGISTRY_FILE = "registry.db"


def igx_home() -> Path:
    """The data directory: `$IGX_HOME`, else `./igx-runs`, as an absolute path."""
    raw = os.environ.get(HOME_ENV) or DEFAULT_HOME
    return Path(raw).expanduser().resolve()


def database_url() -> str:
    """The registry URL: `$IGX_DATABASE_URL`, else a SQLite file inside the data directory."""
    explicit = os.environ.get(DATABASE_URL_ENV)
    if explicit:
        return explicit
    return f"sqlite:///{igx_home() / REGISTRY_FILE}"


def storage_root() -> Path:
    """Where run directories live: `$IGX_STORAGE`, else `<igx_home>/runs`, as an absolute path."""
    raw = os.environ.get(STORAGE_ENV)
    return Path(raw).expanduser().resolve() if raw else igx_home() / "runs"


def run_dir(run_id: str, *, create: bool = False) -> Path:
    """`<storage_root>/<run_id>`, the run's checkpoints and logs; created on request."""
    path = storage_root() / run_id
    if create:
        ensure_dir(path, what="run directory")
    return path


def ensure_home() -> Path:
    """The data directory, created if missing; `ConfigError` if it cannot be written."""
    return ensure_dir(igx_home(), what=HOME_ENV)


def ensure_dir(path: Path, *, what: str) -> Path:
    """Create `path` (and parents) and check that files can be written in it.

    `what` names the setting the path came from, so the one-line error points at the fix.
    """
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{what} {path} is not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{what} {path} cannot be created: {exc.strerror or exc}") from exc
    if not os.access(path, os.W_OK | os.X_OK):
        raise ConfigError(f"{what} {path} is not writable (permission denied)")
    return path
