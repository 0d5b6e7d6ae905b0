"""Bad input: one line naming what was wrong and what is valid, exit 2, nothing stored changed."""


import pytest

from clitools import dump, igx, igx_json

RUN = ("run", "--frames", "2048")


@pytest.mark.parametrize("args, fragment", [
    (("--algo", "ppx", "--env", "late_explore"), "unknown algorithm 'ppx' (did you mean 'ppo'?)"),
    (("--algo", "ppo", "--env", "late_explor"), "late_explore"),
    (("--algo", "ppo", "--env", "late_explore", "--seeds", "0"), "--seeds must be at least 1"),
    (("--algo", "ppo", "--env", "late_explore", "--frames", "-5"), "frames must be positive"),
    (("--algo", "ppo", "--env", "late_explore", "--set", "lrr=1"), "unknown configuration key 'lrr'"),
    (("--algo", "ppo", "--env", "late_explore", "--set", "lr=abc"), "is not a valid float"),
    (("--algo", "ppo", "--env", "late_explore", "--set", "lr"), "key=value"),
    (("--algo", "ppo", "--env", "late_explore", "--precision", "fp16"), "fp32"),
    (("--algo", "ppo", "--env", "late_explore", "--set", "precision=fp16"), "is not one of fp32, bf16"),
    (("--algo", "ppo", "--env", "late_explore", "--batch-seeds", "0"), "--batch-seeds must be at least 1"),
])
def test_bad_run_arguments(igx_home, args, fragment):
    result = igx("run", *args)
    assert result.exit_code == 2, result.output
    assert fragment in result.output
    assert "Traceback" not in result.output
    assert not (igx_home / "registry.db").exists()  # nothing was written


def test_bad_input_leaves_existing_runs_untouched(igx_home):
    assert igx("run", "--algo", "ppo", "--env", "example_1", "--frames", "2048", "--eval-every", "2048",
               "--set", "eval_episodes=16").exit_code == 0
    before = dump(igx_home / "registry.db")
    assert igx("run", "--algo", "nope", "--env", "example_1").exit_code == 2
    assert igx("show", "zzzzzzzz").exit_code == 2
    assert igx("ls", "--status", "sleeping").exit_code == 2
    assert len(igx_json("ls", "--json")) == 1
    assert dump(igx_home / "registry.db") == before  # the content; WAL checkpoints may move bytes


def test_unknown_run_and_status(igx_home):
    result = igx("show", "deadbeef")
    assert result.exit_code == 2 and "deadbeef" in result.output
    result = igx("ls", "--status", "sleeping")
    assert result.exit_code == 2 and "queued" in result.output


def test_unwritable_home(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("IGX_HOME", str(blocker / "home"))
    result = igx("run", "--algo", "ppo", "--env", "example_1", "--frames", "2048")
    assert result.exit_code == 2 and "IGX_HOME" in result.output and "Traceback" not in result.output


def test_database_that_is_not_a_registry(tmp_path, monkeypatch):
    path = tmp_path / "other.db"
    path.write_bytes(b"this is not sqlite at all" * 10)
    monkeypatch.setenv("IGX_DATABASE_URL", f"sqlite:///{path}")
    result = igx("ls")
    assert result.exit_code == 2 and "not an igx registry" in result.output
    assert path.read_bytes() == b"this is not sqlite at all" * 10
