"""`igx rm` deletes only what is igx's, and `igx stop` cancels queued runs (fast, CliRunner, a real
registry file). A registry row may have been edited (a shared PostgreSQL, a copied file): whatever
folder it names, `igx rm` deletes a run's directory only when it is the run's own, checks every
run before deleting anything, and keeps the row when the deletion fails, so that it can be retried.
"""

from __future__ import annotations

import sqlite3
import subprocess

import pytest

from clitools import igx
from igx.runs.records import NewRun, WorkerIdentity
from igx.runs.registry import Registry

pytestmark = pytest.mark.faults


@pytest.fixture
def registry(igx_home):
    with Registry() as opened:
        yield opened


@pytest.fixture
def storage(igx_home):
    root = igx_home / "runs"
    root.mkdir(parents=True, exist_ok=True)
    return root


def add_runs(registry, count: int) -> list[str]:
    new = [NewRun("g", "ppo", "late_explore", seed, 8192, {}) for seed in range(count)]
    return [run.id for run in registry.add_runs(new)]


def point_row_at(igx_home, run_id: str, checkpoint: str | None = None, log: str | None = None) -> None:
    """Edit the row behind igx's back, as someone with the registry file (or the database) could."""
    with sqlite3.connect(igx_home / "registry.db") as conn:
        conn.execute("update runs set checkpoint_path = ?, log_path = ? where id = ?", (checkpoint, log, run_id))


def run_dir_with_files(parent, name: str):
    folder = parent / name
    folder.mkdir(parents=True)
    (folder / "checkpoint-000000002048-a000001.pt").write_bytes(b"weights")
    (folder / "log.txt").write_text("trained\n")
    return folder


def sentinel(folder, name: str = "precious.txt"):
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text("not igx's\n")
    return path


def intact(*paths) -> bool:
    return all(path.is_file() and path.read_text() == "not igx's\n" for path in paths)


def refused(result, *needles: str) -> bool:
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    return (result.exit_code == 2 and len(lines) == 1 and lines[0].startswith("error: not deleting")
            and all(needle in lines[0] for needle in needles))


def still_there(registry, run_id: str) -> bool:
    return registry.get(run_id).id == run_id


# -- refusals --------------------------------------------------------------------------------

def test_a_row_pointing_at_an_unrelated_folder_is_refused(igx_home, registry, tmp_path, fault_table):
    (run_id,) = add_runs(registry, 1)
    elsewhere = tmp_path / "photos"
    keep = sentinel(elsewhere)
    point_row_at(igx_home, run_id, checkpoint=str(elsewhere / "checkpoint-000000002048-a000001.pt"))
    result = igx("rm", run_id, "--yes")
    fault_table.record("igx rm on a row pointing elsewhere", 1, int(result.exit_code == 2 and intact(keep)),
                       "refused in one line, nothing deleted")
    assert refused(result, run_id, str(elsewhere), "not named by the run id"), result.output
    assert intact(keep) and still_there(registry, run_id)


def test_a_relative_path_is_refused_and_the_current_directory_kept(igx_home, registry, tmp_path, monkeypatch,
                                                                  fault_table):
    (run_id,) = add_runs(registry, 1)
    cwd = tmp_path / "where-the-user-is"
    keep = [sentinel(cwd), sentinel(cwd / run_id)]
    monkeypatch.chdir(cwd)
    results = []
    for checkpoint in ("checkpoint-000000002048-a000001.pt", f"{run_id}/checkpoint-000000002048-a000001.pt"):
        point_row_at(igx_home, run_id, checkpoint=checkpoint)
        results.append(igx("rm", run_id, "--yes"))
    fault_table.record("igx rm on a row pointing elsewhere", 2, sum(r.exit_code == 2 for r in results) * intact(*keep),
                       "refused in one line, nothing deleted")
    for result in results:
        assert refused(result, run_id, "relative path"), result.output
    assert intact(*keep) and still_there(registry, run_id)


def test_a_folder_named_by_another_run_is_refused(igx_home, registry, storage, fault_table):
    mine, other = add_runs(registry, 2)
    others_dir = run_dir_with_files(storage, other)
    keep = sentinel(others_dir)
    point_row_at(igx_home, mine, checkpoint=str(others_dir / "checkpoint-000000002048-a000001.pt"))
    result = igx("rm", mine, "--yes")
    fault_table.record("igx rm on a row pointing elsewhere", 1, int(result.exit_code == 2 and intact(keep)),
                       "refused in one line, nothing deleted")
    assert refused(result, mine, str(others_dir), "not named by the run id"), result.output
    assert intact(keep) and len(list(others_dir.iterdir())) == 3
    assert still_there(registry, mine) and still_there(registry, other)


def test_a_symlink_in_place_of_the_run_directory_is_refused(igx_home, registry, storage, tmp_path, fault_table):
    mine, other = add_runs(registry, 2)
    keep = [sentinel(run_dir_with_files(storage, other)), sentinel(tmp_path / "outside")]
    results = []
    for target in (storage / other, tmp_path / "outside"):
        link = storage / mine
        link.unlink(missing_ok=True)
        link.symlink_to(target, target_is_directory=True)
        point_row_at(igx_home, mine, checkpoint=str(link / "checkpoint-000000002048-a000001.pt"))
        results.append(igx("rm", mine, "--yes"))
    fault_table.record("igx rm on a row pointing elsewhere", 2, sum(r.exit_code == 2 for r in results) * intact(*keep),
                       "refused in one line, nothing deleted")
    for result in results:
        assert refused(result, mine, str(storage / mine), "symbolic link"), result.output
    assert intact(*keep) and (storage / mine).is_symlink()
    assert still_there(registry, mine) and still_there(registry, other)


def test_a_run_under_another_storage_root_needs_that_root(igx_home, registry, tmp_path):
    (run_id,) = add_runs(registry, 1)
    other_root = tmp_path / "shared-storage"
    folder = run_dir_with_files(other_root, run_id)
    point_row_at(igx_home, run_id, checkpoint=str(folder / "checkpoint-000000002048-a000001.pt"),
                 log=str(folder / "log.txt"))
    result = igx("rm", run_id, "--yes")
    assert refused(result, run_id, str(folder), f"pass --storage {other_root}"), result.output
    assert folder.is_dir() and still_there(registry, run_id)
    result = igx("rm", run_id, "--yes", "--storage", str(other_root))
    assert result.exit_code == 0, result.output
    assert not folder.exists() and other_root.is_dir()
    assert run_id not in {run.id for run in registry.list_runs()}


def test_one_refused_run_means_nothing_at_all_is_deleted(igx_home, registry, storage, tmp_path):
    good, bad = add_runs(registry, 2)
    good_dir = run_dir_with_files(storage, good)
    point_row_at(igx_home, good, checkpoint=str(good_dir / "checkpoint-000000002048-a000001.pt"))
    keep = sentinel(tmp_path / "elsewhere")
    point_row_at(igx_home, bad, checkpoint=str(tmp_path / "elsewhere" / "checkpoint-000000002048-a000001.pt"))
    result = igx("rm", good, bad, "--yes")
    assert refused(result, bad), result.output
    assert len(list(good_dir.iterdir())) == 2 and intact(keep)
    assert still_there(registry, good) and still_there(registry, bad)


# -- what is deleted -------------------------------------------------------------------------

def test_a_runs_directory_and_replay_gif_are_deleted(igx_home, registry, storage):
    run_id, neighbour = add_runs(registry, 2)
    folder = run_dir_with_files(storage, run_id)
    neighbours = run_dir_with_files(storage, neighbour)
    point_row_at(igx_home, run_id, checkpoint=str(folder / "checkpoint-000000002048-a000001.pt"),
                 log=str(folder / "log.txt"))
    figures = igx_home / "figures"
    gif, other_gif = sentinel(figures, f"{run_id}.gif"), sentinel(figures, f"{neighbour}.gif")
    result = igx("rm", run_id[:6], "--yes")
    assert result.exit_code == 0, result.output
    assert "deleted 1 run(s)" in result.stderr
    assert not folder.exists() and not gif.exists()
    assert intact(other_gif) and len(list(neighbours.iterdir())) == 2 and storage.is_dir()
    assert {run.id for run in registry.list_runs()} == {neighbour}


def test_a_gif_that_is_a_symlink_is_left_alone(igx_home, registry, tmp_path):
    (run_id,) = add_runs(registry, 1)
    target = sentinel(tmp_path / "pictures", "holiday.gif")
    link = igx_home / "figures" / f"{run_id}.gif"
    link.parent.mkdir(parents=True)
    link.symlink_to(target)
    result = igx("rm", run_id, "--yes")
    assert result.exit_code == 0, result.output
    assert f"leaving {link} alone" in result.stderr
    assert link.is_symlink() and intact(target)
    assert not registry.list_runs()


def immutable(folder):
    """Make `folder` undeletable even for root (the tests run as root, who ignores chmod)."""
    done = subprocess.run(["chattr", "+i", str(folder)], capture_output=True, text=True)
    assert done.returncode == 0, f"chattr +i is needed for this test: {done.stderr}"


def test_a_deletion_that_fails_is_reported_and_the_row_kept(igx_home, registry, storage, fault_table):
    run_id, other = add_runs(registry, 2)
    folder = run_dir_with_files(storage, run_id)
    point_row_at(igx_home, run_id, checkpoint=str(folder / "checkpoint-000000002048-a000001.pt"))
    immutable(folder)
    try:
        result = igx("rm", run_id, other, "--yes")
    finally:
        subprocess.run(["chattr", "-i", str(folder)], check=True)
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    fault_table.record("igx rm whose deletion fails (immutable directory)", 1,
                       int(result.exit_code == 1 and len(errors) == 1 and still_there(registry, run_id)),
                       "reported in one line, exit 1, row kept")
    assert result.exit_code == 1, result.output
    assert len(errors) == 1 and "Operation not permitted" in errors[0], result.stderr
    assert f"run {run_id} is kept in the registry" in errors[0] and str(folder) in errors[0]
    assert still_there(registry, run_id) and folder.is_dir()
    assert {run.id for run in registry.list_runs()} == {run_id}  # the other run went
    retried = igx("rm", run_id, "--yes")  # fixed: the row was kept, so the user can simply retry
    assert retried.exit_code == 0, retried.output
    assert not folder.exists() and not registry.list_runs()


def test_a_running_run_needs_force_and_its_worker_is_told_how_it_ends(igx_home, registry):
    (run_id,) = add_runs(registry, 1)
    (claimed,) = registry.claim(WorkerIdentity.current(), run_ids=[run_id])
    assert claimed.status == "running"
    result = igx("rm", run_id, "--yes")
    assert result.exit_code == 2 and "`igx stop` them first or pass --force" in result.stderr
    assert still_there(registry, run_id)
    forced = igx("rm", run_id, "--yes", "--force")
    assert forced.exit_code == 0, forced.output
    assert f"{run_id} was running: its worker stops training it at the next update" in forced.stderr
    assert not registry.list_runs()


# -- igx stop on a queued run ----------------------------------------------------------------

def test_stop_cancels_a_queued_run(igx_home, registry):
    queued, running = add_runs(registry, 2)
    registry.claim(WorkerIdentity.current(), run_ids=[running])
    result = igx("stop", queued, running)
    assert result.exit_code == 0, result.output
    cancelled = f"{queued}: cancelled before it started (status interrupted; `igx resume {queued}` starts it)"
    assert cancelled in result.stderr
    assert f"{running}: stop requested" in result.stderr
    assert registry.get(queued).status == "interrupted"
    assert registry.events(queued)[-1].message == "cancelled before it started"
    assert registry.get(running).stop_requested
    assert [run.id for run in registry.requeue([queued])] == [queued]  # what `igx resume` does
