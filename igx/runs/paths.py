"""Where igx keeps its data: `IGX_HOME` (registry.db, runs/<id>/) and the registry URL.

Run directories live under `$IGX_STORAGE` when it is set (`igx run --storage PATH` sets it for the
workers it starts): with Ray it must be a path every node sees. Otherwise under `<igx_home>/runs`.

Resolving a path never touches the disk; only `ensure_dir` (used when something must be created)
does, so that reading an existing read-only registry works from an unwritable directory.

The registry URL may carry a password. It reaches a worker either in its environment
(`IGX_DATABASE_URL`: local workers, whose environment nobody displays) or as the path of a file
only the user can read (`IGX_DATABASE_URL_FILE`: Ray tasks, whose runtime environment Ray shows
on its dashboard and in its logs). Whatever prints a URL passes it through `hide_passwords`.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from igx.errors import ConfigError

HOME_ENV = "IGX_HOME"
DATABASE_URL_ENV = "IGX_DATABASE_URL"
DATABASE_URL_FILE_ENV = "IGX_DATABASE_URL_FILE"
STORAGE_ENV = "IGX_STORAGE"
DEFAULT_HOME = "igx-runs"  # in the working directory, like MLflow's ./mlruns
REGISTRY_FILE = "registry.db"


def igx_home() -> Path:
    """The data directory: `$IGX_HOME`, else `./igx-runs`, as an absolute path."""
    raw = os.environ.get(HOME_ENV) or DEFAULT_HOME
    return Path(raw).expanduser().resolve()


def database_url() -> str:
    """The registry URL: `$IGX_DATABASE_URL`, else the content of the file named by
    `$IGX_DATABASE_URL_FILE`, else a SQLite file inside the data directory."""
    explicit = os.environ.get(DATABASE_URL_ENV)
    if explicit:
        return explicit
    url_file = os.environ.get(DATABASE_URL_FILE_ENV)
    if url_file:
        return read_database_url_file(Path(url_file))
    return f"sqlite:///{igx_home() / REGISTRY_FILE}"


def read_database_url_file(path: Path) -> str:
    try:
        url = path.read_text(encoding="utf-8").strip()
    except OSError as exc:
        raise ConfigError(f"{DATABASE_URL_FILE_ENV} {path} cannot be read: {exc.strerror or exc}") from exc
    if not url:
        raise ConfigError(f"{DATABASE_URL_FILE_ENV} {path} is empty; it must hold the registry URL")
    return url


# scheme://user:PASSWORD@ (greedy to the token's last "@": a raw "@" inside a password is common),
# and password=VALUE in a query string or a libpq connection string
_USERINFO_PASSWORD = re.compile(r"(?P<head>\b[A-Za-z][A-Za-z0-9+.-]*://[^:/@\s]*):(?P<password>\S*)@")
_PASSWORD_PARAMETER = re.compile(r"(?P<head>\bpassword=)(?P<password>[^&\s]+)", re.IGNORECASE)
HIDDEN = "***"


def hide_passwords(text: str) -> str:
    """`text` with the password of every URL in it replaced by ***: what may be printed or logged."""
    text = _USERINFO_PASSWORD.sub(lambda m: f"{m['head']}:{HIDDEN}@", text)
    return _PASSWORD_PARAMETER.sub(lambda m: f"{m['head']}{HIDDEN}", text)


def url_is_explicit() -> bool:
    """Whether the registry URL was given (`IGX_DATABASE_URL` or its file) rather than the
    default SQLite file, which needs IGX_HOME to exist."""
    return bool(os.environ.get(DATABASE_URL_ENV) or os.environ.get(DATABASE_URL_FILE_ENV))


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
