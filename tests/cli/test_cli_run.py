"""`igx run`, `ls`, `show`, `resume` end to end: real workers, a real SQLite registry."""

import sqlite3
from pathlib import Path

from clitools import igx, igx_json

SMALL = ("--set", "eval_episodes=32")


def test_ppo_smoke_two_seeds_finish_with_evaluations(igx_home):
    result = igx("run", "--algo", "ppo", "--env", "late_explore", "--seeds", "2", "--frames", "16384", "--jobs", "2")
    assert result.exit_code == 0, result.output
    runs = igx_json("ls", "--json")
    assert sorted(r["seed"] for r in runs) == [0, 1]
    assert all(r["status"] == "finished" and r["frames"] == 16384 for r in runs)
    for run in runs:
        shown = igx_json("show", run["id"], "--json")
        assert [e["frames"] for e in shown["evaluations"]] == [0, 8192, 16384]
        assert all(e["episodes"] == 512 for e in shown["evaluations"])
        assert shown["config"]["seed"] == run["seed"] and shown["config"]["algo"] == "ppo"
        assert Path(shown["checkpoint"]).is_file() and Path(shown["log_path"]).is_file()
        assert run["name"] == f"late_explore__ppo__s{run['seed']}"


def test_rerun_is_idempotent_and_adds_missing_seeds(igx_home):
    base = ("run", "--algo", "ppo", "--env", "example_2", "--frames", "4096", "--eval-every", "2048", *SMALL)
    assert igx(*base, "--seeds", "1").exit_code == 0
    first = igx_json("ls", "--json")
    again = igx(*base, "--seeds", "1")
    assert again.exit_code == 0 and "already finished: skipped" in again.output
    assert igx_json("ls", "--json") == first  # nothing re-trained, nothing duplicated
    more = igx(*base, "--seeds", "3")
    assert more.exit_code == 0
    runs = igx_json("ls", "--json")
    assert sorted(r["seed"] for r in runs) == [0, 1, 2]
    assert len({r["group"] for r in runs}) == 1
    assert [r for r in runs if r["seed"] == 0][0]["updated_at"] == first[0]["updated_at"]


def test_ls_filters_quiet_and_limit(igx_home):
    assert igx("run", "--algo", "pg", "--env", "example_1", "--seeds", "2", "--frames", "2048", "--eval-every", "2048", *SMALL).exit_code == 0
    ids = igx("ls", "-q").stdout.split()
    assert len(ids) == 2
    assert igx("ls", "-q", "--limit", "1").stdout.split() == ids[:1]
    assert igx("ls", "-q", "--status", "failed").stdout == ""
    assert len(igx_json("ls", "--json", "--env", "igx/GraphExample1-v0", "--algo", "ppo")) == 2
    table = igx("ls").stdout
    assert "example_1__ppo__s0" in table and "finished" in table


def test_resume_continues_an_interrupted_run(igx_home):
    assert igx("run", "--algo", "ppo", "--env", "example_3", "--frames", "8192", "--eval-every", "2048", *SMALL).exit_code == 0
    run = igx_json("ls", "--json")[0]
    db = sqlite3.connect(igx_home / "registry.db")
    db.execute("UPDATE runs SET status='interrupted', frames=0 WHERE id=?", (run["id"],))
    db.commit()
    db.close()
    assert igx_json("ls", "--json")[0]["status"] == "interrupted"
    result = igx("resume")
    assert result.exit_code == 0, result.output
    resumed = igx_json("ls", "--json")[0]
    # its checkpoint was already at the full budget: it ends with no update, and the row still
    # says how far it trained (not the 0 a heartbeat sent before the checkpoint loaded)
    assert resumed["status"] == "finished" and resumed["frames"] == 8192
    assert "nothing to resume" in igx("resume").output


def test_figure2_grid_queues_every_panel_and_narrows(igx_home):
    result = igx("run", "--figure", "2", "--minigrid", "--algo", "bc", "--frames", "2048", "--eval-every", "2048",
                 "--set", "eval_episodes=8", "--jobs", "2")
    assert result.exit_code == 0, result.output
    runs = igx_json("ls", "--json")
    assert sorted(r["env"] for r in runs) == sorted(["single_branch", "backtrack_1", "backtrack_2", "early_explore_1",
                                                      "early_explore_2", "early_explore_3", "late_explore", "open"])
    assert {r["algo"] for r in runs} == {"teacher_distill"} and all(r["status"] == "finished" for r in runs)
    for args, fragment in ((("--figure", "2", "--algo", "cosil"), "not in Figure 2"),
                           (("--figure", "3"), "valid: 2"),
                           (("--minigrid", "--algo", "ppo"), "pass --figure 2"),
                           ((), "give --algo and --env")):
        bad = igx("run", *args)
        assert bad.exit_code == 2 and fragment in bad.output


def test_repeated_algo_and_env_train_every_pair_and_a_bad_one_queues_nothing(igx_home):
    """--algo and --env repeat: every --algo x every --env (once each, aliases included), with --figure 2
    too; a name that is not valid anywhere in the list is refused before anything is queued."""
    tiny = ("--frames", "2048", "--eval-every", "2048", "--set", "eval_episodes=8", "--jobs", "2")
    result = igx("run", "--algo", "ppo", "--algo", "bc", "--algo", "teacher_distill", "--env", "example_1",
                 "--env", "example_2", *tiny)
    assert result.exit_code == 0, result.output
    pairs = sorted((r["algo"], r["env"]) for r in igx_json("ls", "--json"))
    assert pairs == [("ppo", "example_1"), ("ppo", "example_2"), ("teacher_distill", "example_1"),
                     ("teacher_distill", "example_2")]
    narrowed = igx("run", "--figure", "2", "--minigrid", "--env", "single_branch", "--env", "open", "--algo", "ppo",
                   "--algo", "elf", *tiny)
    assert narrowed.exit_code == 0, narrowed.output
    grid = sorted((r["algo"], r["env"]) for r in igx_json("ls", "--json") if r["env"] in ("single_branch", "open"))
    assert grid == [("elf", "open"), ("elf", "single_branch"), ("ppo", "open"), ("ppo", "single_branch")]
    before = igx_json("ls", "--json")
    for args, fragment in ((("--algo", "ppo", "--algo", "nope", "--env", "example_1"), "nope"),
                           (("--algo", "ppo", "--env", "example_1", "--env", "nowhere"), "nowhere"),
                           (("--figure", "2", "--algo", "ppo", "--algo", "cosil"), "not in Figure 2")):
        bad = igx("run", *args, *tiny)
        assert bad.exit_code == 2 and fragment in bad.output and "Traceback" not in bad.output
    assert igx_json("ls", "--json") == before


def test_seeds_train_together_by_default_and_bf16_is_a_group_of_its_own(igx_home):
    base = ("run", "--algo", "ppo", "--env", "example_1", "--seeds", "4", "--frames", "4096", "--eval-every", "2048",
            *SMALL, "--jobs", "2")
    assert igx(*base).exit_code == 0
    runs = igx_json("ls", "--json")
    per_worker = [[r["pid"] for r in runs].count(pid) for pid in {r["pid"] for r in runs}]
    assert all(count % 2 == 0 for count in per_worker)  # batches of two seeds (4 runs over 2 jobs)
    assert igx(*base, "--precision", "bf16").exit_code == 0
    groups = {}
    for run in igx_json("ls", "--json"):
        groups.setdefault(run["group"], []).append(igx_json("show", run["id"], "--json")["config"]["precision"])
    assert sorted(sorted(set(p)) for p in groups.values()) == [["bf16"], ["fp32"]]


def test_one_worker_trains_one_configuration_on_two_maps_and_each_run_as_alone(igx_home, tmp_path, monkeypatch):
    """`igx run` over two Minigrid maps with one job: one worker claims all four runs (one batch
    key), and every run's evaluations equal those of the same run trained one by one."""
    base = ("run", "--algo", "ppo", "--env", "late_explore", "--env", "open", "--seeds", "2", "--frames", "4096",
            "--eval-every", "2048", *SMALL, "--jobs", "1")

    def evaluations_by_run() -> dict:  # evaluations, and every training metric's summary (losses too)
        shown = {(r["env"], r["seed"]): igx_json("show", r["id"], "--json") for r in igx_json("ls", "--json")}
        return {key: ([(e["frames"], e["return_mean"], e["episode_length_mean"]) for e in run["evaluations"]],
                      run["metrics"]) for key, run in shown.items()}

    assert igx(*base).exit_code == 0
    runs = igx_json("ls", "--json")
    # one claim: one worker, one start for all four
    assert len(runs) == 4 and len({r["group"] for r in runs}) == 2
    assert len({r["pid"] for r in runs}) == 1 and len({r["started_at"] for r in runs}) == 1
    together = evaluations_by_run()
    monkeypatch.setenv("IGX_HOME", str(tmp_path / "alone"))
    assert igx(*base, "--batch-seeds", "1").exit_code == 0
    assert len({r["started_at"] for r in igx_json("ls", "--json")}) == 4  # really one by one
    assert evaluations_by_run() == together
    assert together[("open", 0)][1] != together[("late_explore", 0)][1]  # the maps' runs differ


def test_batch_size_rule():
    from types import SimpleNamespace

    from igx.cli.run import ExecutorKind, batch_size

    # stand-ins: a real Placement for Ray imports ray, which the Ray tests must import first
    local, ray = SimpleNamespace(executor=ExecutorKind.local), SimpleNamespace(executor=ExecutorKind.ray)
    assert batch_size(None, runs=720, jobs=2, placement=local) == 20  # the default
    assert batch_size(None, runs=10, jobs=2, placement=local) == 5  # every job gets work
    assert batch_size(None, runs=1, jobs=2, placement=local) == 1
    assert batch_size(3, runs=720, jobs=2, placement=local) == 3
    assert batch_size(None, runs=4, jobs=2, placement=ray) == 20  # Ray splits by its own CPUs
