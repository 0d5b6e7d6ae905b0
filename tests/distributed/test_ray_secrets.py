"""The registry password stays out of Ray: a sweep through Ray into PostgreSQL, with a password in
the URL, trains, while the password is in no task's runtime environment (what Ray shows on its
dashboard), in none of Ray's session files (its logs), and in none of igx's logs or output.

The throwaway PostgreSQL server trusts loopback, so any password is accepted: the URL carries one
as a production URL would, and the workers really connect with it.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from clitools import igx, igx_json

pytestmark = pytest.mark.timeout(300)  # a hang guard

PASSWORD = "raysecret-Zt5wP2"
SWEEP = ["--algo", "ppo", "--env", "example_1", "--frames", "2048", "--eval-every", "2048",
         "--set", "eval_episodes=16", "--set", "num_envs=8", "--seeds", "2",
         "--batch-seeds", "1", "--executor", "ray"]


@pytest.fixture
def submitted(monkeypatch):
    """The options of every Ray task igx submits, as Ray receives them, and the mode of the URL
    file each names (checked while the file exists)."""
    from ray.remote_function import RemoteFunction

    seen: list[dict] = []
    real_options = RemoteFunction.options

    def spy(self, **options):
        env = options.get("runtime_env", {}).get("env_vars", {})
        url_file = env.get("IGX_DATABASE_URL_FILE")
        seen.append({**options, "url_file_mode": stat.S_IMODE(os.stat(url_file).st_mode) if url_file else None})
        return real_options(self, **options)

    monkeypatch.setattr(RemoteFunction, "options", spy)
    return seen


def session_files() -> list[Path]:
    import ray

    session = Path(ray._private.worker._global_node.get_session_dir_path())
    return [path for path in session.rglob("*") if path.is_file() and not path.is_symlink()]


def holding(paths: list[Path], secret: str) -> list[Path]:
    found = []
    for path in paths:
        try:
            if secret.encode() in path.read_bytes():
                found.append(path)
        except OSError:  # a socket or a file Ray removed meanwhile
            continue
    return found


def test_a_password_in_the_registry_url_reaches_no_ray_runtime_env_or_log(ray_cluster, cluster_home, monkeypatch,
                                                                         submitted):
    url = os.environ["IGX_DATABASE_URL"].replace("://igx@", f"://igx:{PASSWORD}@")
    monkeypatch.setenv("IGX_DATABASE_URL", url)
    storage = cluster_home / "storage"
    result = igx("run", *SWEEP, "--storage", str(storage))
    assert result.exit_code == 0, result.output
    runs = igx_json("ls", "--json")
    assert [run["status"] for run in runs] == ["finished", "finished"]  # the workers used the URL

    assert PASSWORD not in repr(submitted)  # the storage probes' tasks too
    batches = [options for options in submitted if "runtime_env" in options]
    assert len(batches) == 2
    for options in batches:
        env = options["runtime_env"]["env_vars"]
        assert "IGX_DATABASE_URL" not in env and PASSWORD not in repr(options)
        assert Path(env["IGX_DATABASE_URL_FILE"]).parent == storage and options["url_file_mode"] == 0o600
    assert not list(storage.glob(".igx-registry-url-*"))  # removed when the command ended

    assert PASSWORD not in result.output
    assert holding(session_files(), PASSWORD) == []  # Ray's logs, including the workers' output
    assert holding([p for p in cluster_home.rglob("*") if p.is_file()], PASSWORD) == []  # igx's logs
