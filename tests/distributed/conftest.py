"""The real things, started once per test session on loopback: a Ray cluster here, and the
PostgreSQL server of tests/conftest.py.

Missing dependencies fail these tests with what to install; they never skip, since a skipped test
would hide a regression (CI installs `.[test,ray,postgres]` and Debian's `postgresql`).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))  # helpers beside this file, in spawned children too


# Ray otherwise advertises the machine's outward address; this makes it bind and advertise
# 127.0.0.1, so every byte between driver, GCS, raylet and workers stays on loopback. It must be set
# before Ray is first imported, and subprocess drivers inherit it.
RAY_LOOPBACK_ENV = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}
# Ray starts its workers at nice 15 (RAY_worker_niceness), so that its own daemons stay responsive
# on a busy node. On a test machine whose cores another job keeps busy at nice 0, that leaves the
# workers a few percent of a core: importing torch took 48 s instead of 3 and the sweeps ran past
# every hang guard. The test cluster's workers compete at the same priority as everything else.
RAY_WORKER_PRIORITY_ENV = {"RAY_worker_niceness": "0"}
RAY_CPUS = 2  # this machine's size: two runs train at once, a third waits as a pending task


def require(module: str, extra: str):
    try:
        return __import__(module)
    except ImportError:
        pytest.fail(f"{module} is not installed: pip install '.[{extra}]' (the distributed tests need it)",
                    pytrace=False)


@pytest.fixture(scope="session")
def ray_cluster():
    """A local Ray cluster bound to 127.0.0.1; this process is its first driver. Yields the
    address other drivers (`igx run --ray-address`, RAY_ADDRESS) attach to."""
    os.environ.update(RAY_LOOPBACK_ENV)
    os.environ.update(RAY_WORKER_PRIORITY_ENV)  # read by the raylet this process starts
    ray = require("ray", "ray")
    from ray._private import ray_constants

    assert not ray_constants.ENABLE_RAY_CLUSTER, "ray was imported before the loopback setting"
    ray.init(num_cpus=RAY_CPUS, include_dashboard=False, _node_ip_address="127.0.0.1",
             object_store_memory=200 * 2**20, logging_level="WARNING", log_to_driver=False)
    yield ray.get_runtime_context().gcs_address
    ray.shutdown()


@pytest.fixture
def cluster_home(tmp_path, monkeypatch, pg_url):
    """IGX_HOME in a temp folder, the registry on PostgreSQL, storage in a folder of its own."""
    monkeypatch.setenv("IGX_HOME", str(tmp_path / "home"))
    monkeypatch.setenv("IGX_DATABASE_URL", pg_url)
    monkeypatch.delenv("IGX_STORAGE", raising=False)
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    return tmp_path
