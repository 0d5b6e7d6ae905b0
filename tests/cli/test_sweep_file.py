"""Sweep files: `igx run --config sweep.toml` makes the groups the equivalent `igx run` commands make,
re-running it resumes like `igx run`, `igx show ID --toml` writes a run back in the same format;
bad files, and a key set two ways (a file's key twice, `--set frames=` with `--frames`), are one
line, exit 2, nothing queued."""

import tomllib

import pytest

from clitools import igx, igx_json

SWEEP = """
algorithms = ["ppo", "bc"]
environments = "example_1"
seeds = "0..1"
frames = 2048
eval_every = 2048
eval_episodes = 8

[set]
lr = [1e-3, 5e-4]
gamma = 0.9
"""
# the `igx run` commands the file stands for, one per grid point
COMMANDS = [["run", "--algo", algo, "--env", "example_1", "--seeds", "0..1", "--frames", "2048", "--eval-every",
             "2048", "--eval-episodes", "8", "--set", f"lr={lr}", "--set", "gamma=0.9"]
            for algo in ("ppo", "bc") for lr in ("1e-3", "5e-4")]


@pytest.fixture
def queue_only(monkeypatch):
    """Queue for real, train nothing: record what each command would have trained."""
    started = []
    monkeypatch.setattr("igx.cli.run.execute", lambda registry, run_ids, *a, **k: started.append(run_ids) or 0)
    return started


def queued_groups() -> set[tuple]:
    return {(r["group"], r["algo"], r["env"], r["seed"]) for r in igx_json("ls", "--json", "--all")}


def test_a_sweep_file_makes_the_groups_its_commands_make(igx_home, tmp_path, monkeypatch, queue_only):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(SWEEP)
    assert igx("run", "--config", str(sweep)).exit_code == 0
    from_file = queued_groups()
    assert len(from_file) == 8 and len({group for group, *_ in from_file}) == 4
    monkeypatch.setenv("IGX_HOME", str(tmp_path / "by-commands"))
    for command in COMMANDS:
        result = igx(*command)
        assert result.exit_code == 0, result.output
    assert queued_groups() == from_file


def test_rerunning_a_sweep_file_skips_what_finished_and_adds_what_is_missing(igx_home, tmp_path, monkeypatch):
    sweep = tmp_path / "sweep.toml"
    text = ('algorithms = "ppo"\nenvironments = ["example_1"]\nframes = 2048\neval_every = 2048\n'
            'eval_episodes = 8\n[set]\nlr = [1e-3, 5e-4]\n')
    sweep.write_text(text)
    first = igx("run", "--config", str(sweep), "--jobs", "1")
    assert first.exit_code == 0, first.output
    runs = igx_json("ls", "--json")
    assert len(runs) == 2 and all(r["status"] == "finished" and r["seed"] == 0 for r in runs)
    again = igx("run", "--config", str(sweep))
    assert again.exit_code == 0 and again.stderr.count("already finished: skipped") == 2, again.output
    assert igx_json("ls", "--json") == runs  # nothing trained again

    started = []  # what a bigger sweep would train, recorded instead of trained
    monkeypatch.setattr("igx.cli.run.execute", lambda registry, run_ids, *a, **k: started.append(run_ids) or 0)
    sweep.write_text("seeds = 2\n" + text)
    more = igx("run", "--config", str(sweep))
    assert more.exit_code == 0 and more.stderr.count("already finished: skipped") == 2, more.output
    added = [r for r in igx_json("ls", "--json") if r["id"] not in {run["id"] for run in runs}]
    assert sorted(r["seed"] for r in added) == [1, 1] and {r["group"] for r in added} == {r["group"] for r in runs}
    assert sorted(started[0]) == sorted(r["id"] for r in added)


def test_show_toml_is_a_sweep_file_of_the_same_group(igx_home, tmp_path):
    made = igx("run", "--algo", "ppo", "--env", "example_2", "--frames", "3000", "--eval-every", "2048",
               "--eval-episodes", "8", "--set", "lr=5e-4", "--set", "entropy_coef=0.02", "--seed", "3")
    assert made.exit_code == 0, made.output
    (run,) = igx_json("ls", "--json")
    shown = igx("show", run["id"], "--toml")
    assert shown.exit_code == 0, shown.output
    parsed = tomllib.loads(shown.stdout)
    config = igx_json("show", run["id"], "--json")["config"]
    assert parsed["algorithms"] == ["ppo"] and parsed["environments"] == [config["env"]] and parsed["seed"] == 3
    assert {**parsed["set"], **{k: parsed[k] for k in ("frames", "eval_every", "eval_episodes", "precision")}} == {
        k: v for k, v in config.items() if k not in ("algo", "env", "seed")}
    assert parsed["frames"] == 4096  # the resolved value (3000 rounded up to whole updates), not what was typed
    copied = tmp_path / "copied.toml"
    copied.write_text(shown.stdout)
    again = igx("run", "--config", str(copied))
    assert again.exit_code == 0, again.output
    assert f"group {run['group']}:" in again.stderr and "already finished: skipped" in again.stderr
    assert igx_json("ls", "--json") == [run]
    both = igx("show", run["id"], "--toml", "--json")
    assert both.exit_code == 2 and "--toml and --json" in both.stderr


BASE = 'algorithms = ["ppo"]\nenvironments = ["example_1"]\n'


@pytest.mark.parametrize("text, fragments", [
    (BASE + "algos = 1\n", ["unknown key 'algos'", "valid keys: algorithms, environments, seeds, seed, frames"]),
    (BASE + "lr = 1e-3\n", ["unknown key 'lr'", "[set] table"]),
    (BASE + "[set]\nlrr = 1e-3\n", ["unknown configuration key 'lrr'", "did you mean 'lr'", "valid keys: adam_eps"]),
    (BASE + "[set]\nlr = 'fast'\n", ["lr='fast' is not a valid float"]),
    (BASE + "[set]\nlr = []\n", ["set.lr", "empty list"]),
    (BASE + "[set]\nlr = {a = 1}\n", ["set.lr", "a number, a string or a boolean"]),
    (BASE + "[set]\nclip_eps = [0.2, 0]\n", ["clip_eps must lie in (0, 1]", "got 0"]),
    (BASE + "precision = 'fp16'\n", ["precision='fp16' is not one of fp32, bf16"]),
    (BASE + "frames = 2048\n[set]\nframes = 4096\n", ["frames is set twice", "set.frames"]),
    (BASE + "seeds = '4..1'\n", ["seeds 4..1 in", "is empty"]),
    (BASE + "seeds = 3\nseed = 1\n", ["seed and seeds", "both choose the seeds"]),
    (BASE + "seed = 1.5\n", ["seed in", "must be an integer"]),
    ('environments = ["example_1"]\n', ["names no algorithms", "igx algos"]),
    ('algorithms = ["pppo"]\nenvironments = ["example_1"]\n', ["unknown algorithm 'pppo'", "valid:"]),
    ('algorithms = []\nenvironments = ["example_1"]\n', ["algorithms in", "non-empty list of names"]),
    ('algorithms = ["ppo"]\nenvironments = ["nowhere"]\n', ["nowhere"]),
    (BASE + "frames = \n", ["is not valid TOML"]),
])
def test_bad_sweep_files_are_one_line_exit_2_and_nothing_is_queued(igx_home, tmp_path, text, fragments):
    sweep = tmp_path / "bad.toml"
    sweep.write_text(text)
    assert_refused(igx("run", "--config", str(sweep)), igx_home, fragments)


@pytest.mark.parametrize("option", [["--algo", "ppo"], ["--env", "example_1"], ["--figure", "2"], ["--minigrid"],
                                    ["--seeds", "3"], ["--seed", "0"], ["--frames", "2048"], ["--eval-every", "2048"],
                                    ["--eval-episodes", "8"], ["--set", "lr=1e-3"], ["--precision", "fp32"]])
def test_config_with_an_option_that_says_what_to_train_is_refused(igx_home, tmp_path, option):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(SWEEP)
    assert_refused(igx("run", "--config", str(sweep), *option), igx_home, [f"and {option[0]} both say what to train"])


def test_a_missing_sweep_file_is_named(igx_home, tmp_path):
    assert_refused(igx("run", "--config", str(tmp_path / "none.toml")), igx_home, ["none.toml: no such file"])


@pytest.mark.parametrize("key, option, value", [("frames", "--frames", "2048"), ("eval_every", "--eval-every", "2048"),
                                                ("eval_episodes", "--eval-episodes", "8"),
                                                ("precision", "--precision", "fp32")])
def test_set_and_the_option_of_the_same_key_are_refused_together(igx_home, key, option, value):
    result = igx("run", "--algo", "ppo", "--env", "example_1", "--set", f"{key}={value}", option, value)
    assert_refused(result, igx_home, [f"--set {key}={value} and {option} {value} both set {key}"])


def assert_refused(result, home, fragments: list[str]) -> None:
    errors = [line for line in result.stderr.splitlines() if line.startswith("error: ")]
    assert result.exit_code == 2, result.output
    assert len(errors) == 1, result.stderr
    for fragment in fragments:
        assert fragment in errors[0], (fragment, errors[0])
    assert "Traceback" not in result.output
    assert not (home / "registry.db").exists()
