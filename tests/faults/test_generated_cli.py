"""Bad input, generated (default suite): hypothesis over `igx run`'s options (invalid ones only:
nothing may train), ids, and the filters of `ls`, `show` and `compare` -> exit 0 or 2, a clear
message for 2, never a traceback, and the registry byte-identical afterwards."""

from __future__ import annotations

import string

import pytest
from hypothesis import given
from hypothesis import strategies as st

from clitools import dump, igx
from faults.harness import generated
from igx.agents.config import resolve
from igx.runs.records import STATUSES, Evaluation, NewRun
from igx.runs.registry import Registry

pytestmark = pytest.mark.faults

VALID_RUN = ["--algo", "ppo", "--env", "example_1", "--frames", "2048", "--eval-every", "2048",
             "--set", "eval_episodes=16"]
CONFIG_KEYS = set(resolve("ppo", "example_1", "graph", {}).config)
# not frames or eval_every: the options of VALID_RUN would override a bad --set of them
POSITIVE_INTS = ["num_envs", "steps_per_env", "epochs", "minibatch_size", "eval_episodes"]
POSITIVE_FLOATS = ["lr", "adam_eps"]
NUMBERS_THAT_ARE_WORDS = {"nan", "inf", "infinity"}  # what float() accepts among letter-only strings

words = st.text(alphabet=string.ascii_letters, min_size=1, max_size=12)
not_a_number = words.filter(lambda w: w.lower() not in NUMBERS_THAT_ARE_WORDS)
# no subnormal floats: the test process flushes them to zero (tests/conftest.py, as the workers do)
floats = st.floats(allow_nan=False, allow_subnormal=False)
not_an_integer = st.one_of(not_a_number, floats.filter(lambda f: not f.is_integer()).map(repr))


@pytest.fixture
def guarded_training(monkeypatch):
    """Should a generated input be valid after all, record it instead of training."""
    started = []
    monkeypatch.setattr("igx.cli.run.execute", lambda registry, run_ids, *a, **k: started.append(run_ids) or 0)
    return started


def invalid_set_option():
    """`--set` values that must be refused: no '=', unknown keys, ill-typed or out-of-range values."""
    return st.one_of(
        words.map(lambda w: w.replace("=", "")),
        st.tuples(words.filter(lambda k: k not in CONFIG_KEYS), st.text(max_size=8)).map("=".join),
        st.tuples(st.sampled_from(POSITIVE_INTS), st.one_of(not_an_integer, st.integers(max_value=0).map(str))).map("=".join),
        st.tuples(st.sampled_from(POSITIVE_FLOATS), st.one_of(not_a_number, st.floats(max_value=0, allow_subnormal=False).map(repr))).map("=".join),
        st.tuples(st.sampled_from(["gamma", "gae_lambda"]),
                  floats.filter(lambda f: not 0 <= f <= 1).map(repr)).map("=".join),
        st.text(max_size=8).filter(lambda v: v.strip() != "fp32").map(lambda v: f"precision={v}"),
    )


def invalid_run_arguments():
    """A valid `igx run` with exactly one option made invalid."""
    bad_count = st.one_of(st.integers(max_value=0).map(str), not_an_integer)
    return st.one_of(
        bad_count.map(lambda v: ["--seeds", v]),
        bad_count.map(lambda v: ["--frames", v]),
        bad_count.map(lambda v: ["--jobs", v]),
        bad_count.map(lambda v: ["--eval-every", v]),
        invalid_set_option().map(lambda v: ["--set", v]),
    )


def clear_failure(result) -> bool:
    """Exit 2 with a message and no traceback: igx's one `error:` line, or click's usage error."""
    text = result.output
    igx_error = [line for line in result.stderr.splitlines() if line.startswith("error: ")]
    return result.exit_code == 2 and "Traceback" not in text and (len(igx_error) == 1 or "Error" in text)


@generated()
@given(bad=invalid_run_arguments())
def test_invalid_run_options_are_refused_before_anything_is_queued(igx_home, guarded_training, bad, fault_table):
    result = igx("run", *VALID_RUN, *bad)
    nothing_queued = guarded_training == [] and not (igx_home / "registry.db").exists()
    fault_table.record("generated invalid `igx run` options", 1, int(clear_failure(result) and nothing_queued),
                       "exit 2, a message, no traceback, nothing queued")
    assert clear_failure(result), (bad, result.output)
    assert nothing_queued


@pytest.fixture
def registry_file(igx_home):
    """Three runs of two algorithms, one finished with an evaluation: (path, run ids)."""
    igx_home.mkdir()
    path = igx_home / "registry.db"
    with Registry(f"sqlite:///{path}") as registry:
        runs = registry.add_runs([NewRun(f"g{s % 2}", ("ppo", "elf")[s % 2], "example_1", s, 2048, {})
                                  for s in range(3)])
        registry.add_evaluations(runs[0].id, [Evaluation(runs[0].id, 2048, 0.5, 0.1, 3.0, 0.5, 16)])
        registry.set_status(runs[0].id, "finished")
    return path, [run.id for run in runs]


def answered_or_explained(result) -> bool:
    return result.exit_code == 0 or clear_failure(result)


status_filter = st.one_of(st.sampled_from(STATUSES), st.text(max_size=10))
name_filter = st.one_of(st.sampled_from(["ppo", "PPO", "elf", "example_1", "late_explore"]), st.text(max_size=10))


@generated()
@given(status=st.none() | status_filter, algo=st.none() | name_filter, env=st.none() | name_filter,
       group=st.none() | st.sampled_from(["g0", "g1"]) | st.text(max_size=8), limit=st.integers(-3, 100),
       show_all=st.booleans(), output=st.sampled_from([[], ["--json"], ["-q"]]))
def test_ls_filters_answer_or_explain(registry_file, status, algo, env, group, limit, show_all, output,
                                     fault_table):
    path, _ = registry_file
    before = dump(path)
    options = [*(["--status", status] if status is not None else []), *(["--algo", algo] if algo is not None else []),
               *(["--env", env] if env is not None else []), *(["--group", group] if group is not None else []),
               "--limit", str(limit), *(["--all"] if show_all else []), *output]
    result = igx("ls", *options)
    must_refuse = status not in (None, *STATUSES) or (limit < 1 and not show_all)
    unchanged = dump(path) == before
    fault_table.record("generated `igx ls` filters", 1,
                       int(answered_or_explained(result) and unchanged and (result.exit_code == 2) >= must_refuse),
                       "exit 0, or 2 with a message; registry unchanged")
    assert answered_or_explained(result), (options, result.output)
    if must_refuse:
        assert result.exit_code == 2, (options, result.output)
    assert unchanged


@generated()
@given(text=st.text(max_size=12), as_json=st.booleans())
def test_any_id_shows_a_run_or_says_which_id_is_unknown(registry_file, text, as_json, fault_table):
    path, ids = registry_file
    before = dump(path)
    result = igx("show", text, *(["--json"] if as_json else []))
    shown_rightly = result.exit_code != 0 or any(run_id.startswith(text.strip().lower()) for run_id in ids)
    unchanged = dump(path) == before
    fault_table.record("generated `igx show` ids", 1, int(answered_or_explained(result) and shown_rightly and unchanged),
                       "the run, or exit 2 naming the id; registry unchanged")
    assert answered_or_explained(result), (text, result.output)
    assert shown_rightly and unchanged


@generated()
@given(envs=st.lists(name_filter, max_size=2), algos=st.lists(name_filter, max_size=2),
       resamples=st.integers(-2, 30), frames_at=st.none() | st.integers(-2, 5000))
def test_compare_filters_answer_or_explain(registry_file, envs, algos, resamples, frames_at, fault_table):
    path, _ = registry_file
    before = dump(path)
    options = [*(f"--env={e}" for e in envs), *(f"--algo={a}" for a in algos), "--resamples", str(resamples),
               *(["--frames-at", str(frames_at)] if frames_at is not None else []), "--json"]
    result = igx("compare", *options)
    unchanged = dump(path) == before
    fault_table.record("generated `igx compare` filters", 1,
                       int(answered_or_explained(result) and unchanged and (result.exit_code == 2) >= (resamples < 1)),
                       "exit 0, or 2 with a message; registry unchanged")
    assert answered_or_explained(result), (options, result.output)
    if resamples < 1:
        assert result.exit_code == 2
    assert unchanged
