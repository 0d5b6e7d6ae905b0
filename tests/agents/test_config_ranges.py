"""Every numeric configuration key has a declared range, and resolve refuses values outside it."""

from __future__ import annotations

import math
import sys

import pytest

from clitools import igx, igx_json
from igx.agents import spec
from igx.agents.config import RANGES, defaults_for, frames_per_update, is_number, resolve, round_up
from igx.errors import ConfigError

FAMILY_ENVS = {"minigrid": "late_explore", "graph": "example_1", "vizdoom": "monster_room_1"}
SMALLEST_NORMAL = sys.float_info.min  # not a subnormal: the test process flushes those to zero (conftest)
ROUNDED_UP = ("frames", "eval_every")  # to whole updates


def numeric_keys(algo: str, family: str) -> list[str]:
    """From the defaults, not `resolve`, which a key without a range would stop before this test."""
    defaults = defaults_for(spec.get_algorithm(algo), family)
    return sorted(key for key, value in defaults.items() if is_number(value))


COMBINATIONS = [(algo, family) for algo in spec.algorithm_ids() for family in FAMILY_ENVS]
GRID = [(algo, family, key) for algo, family in COMBINATIONS for key in numeric_keys(algo, family)]


def test_every_numeric_key_of_every_algorithm_and_family_declares_a_range():
    missing = sorted({(key, algo, family) for algo, family, key in GRID if key not in RANGES})
    assert missing == []
    stale = sorted(set(RANGES) - {key for _, _, key in GRID})  # a range no configuration reads
    assert stale == []
    for algo, family in COMBINATIONS:  # the defaults are what resolve checks
        config = resolve(algo, FAMILY_ENVS[family], family, {}).config
        assert sorted(key for key, value in config.items() if is_number(value)) == numeric_keys(algo, family)


def step_past(bound: float, direction: int) -> float:
    """The next float past `bound` in `direction` (+1 up, -1 down), never a subnormal."""
    if bound == 0:
        return direction * SMALLEST_NORMAL
    return math.nextafter(bound, direction * math.inf)


def cases(key: str, integer: bool) -> list[tuple[object, bool]]:
    """(value, accepted) at, just past and just inside each finite bound of `key`'s range."""
    valid = RANGES[key]
    out = []
    for bound, is_open, outward in ((valid.low, valid.low_open, -1), (valid.high, valid.high_open, 1)):
        if bound is None:
            continue
        if integer:
            out += [(bound, not is_open), (bound + outward, False), (bound - outward, True)]
        elif is_open:
            out += [(float(bound), False), (step_past(bound, -outward), True)]
        else:
            out += [(float(bound), True), (step_past(bound, outward), False)]
    return out


def companions(key: str, value, family: str) -> dict:
    """Other keys set so that the cross-key checks (rollout size, recurrence, eval_pool) allow `value`."""
    recurrent = {"recurrence": 1} if family == "vizdoom" else {}  # divides any steps_per_env, minibatch
    if key == "num_envs":
        return {"minibatch_size": 64}  # within one rollout of a single env, a multiple of the recurrence
    if key == "steps_per_env":
        return {"minibatch_size": 1, **recurrent}
    if key == "minibatch_size":
        return {"num_envs": RANGES["num_envs"].high, "steps_per_env": RANGES["steps_per_env"].high, **recurrent}
    if key == "recurrence":
        return {"steps_per_env": value, "minibatch_size": value}
    if key == "eval_episodes":
        return {"eval_pool": 0}
    if key == "eval_pool" and value > 0:
        return {"eval_episodes": value}
    return {}


def typed(value) -> str:
    return repr(value) if isinstance(value, float) else str(value)


@pytest.mark.parametrize("algo, family, key", GRID)
def test_values_past_each_bound_are_refused_and_values_at_or_inside_accepted(algo, family, key):
    default = resolve(algo, FAMILY_ENVS[family], family, {}).config[key]
    valid = RANGES[key]
    assert valid.holds(default)
    for value, accepted in cases(key, isinstance(default, int)):
        if accepted:
            overrides = {**companions(key, value, family), key: typed(value)}
            config = resolve(algo, FAMILY_ENVS[family], family, overrides).config
            unit = frames_per_update(spec.get_algorithm(algo), config)
            assert config[key] == (round_up(value, unit) if key in ROUNDED_UP else value)
            continue
        with pytest.raises(ConfigError) as info:  # the range is checked before the keys' relations
            resolve(algo, FAMILY_ENVS[family], family, {key: typed(value)})
        message = str(info.value)
        assert f"{key} must {valid.describe()}" in message and message.endswith(f"got {typed(value)}")
        assert "\n" not in message


def test_the_message_says_the_key_the_range_and_why():
    with pytest.raises(ConfigError) as info:
        resolve("ppo", "late_explore", "minigrid", {"max_grad_norm": "-1"})
    assert str(info.value).startswith("max_grad_norm must be positive (gradient-norm clipping bound")
    assert str(info.value).endswith("got -1")
    with pytest.raises(ConfigError, match=r"^clip_eps must lie in \(0, 1\] "):
        resolve("ppo", "late_explore", "minigrid", {"clip_eps": "0"})


def test_rounding_up_cannot_push_frames_past_the_bound():
    top = RANGES["frames"].high  # 2**40 is a whole number of updates of 3 envs x 128 steps only if 3 divides it
    with pytest.raises(ConfigError, match="frames must be positive and at most 1099511627776 .* rounds up to"):
        resolve("ppo", "late_explore", "minigrid", {"num_envs": "3", "minibatch_size": "128", "frames": str(top)})
    with pytest.raises(ConfigError, match="eval_every must .* rounds up to"):
        resolve("ppo", "late_explore", "minigrid", {"num_envs": "3", "minibatch_size": "128", "eval_every": str(top)})
    assert resolve("ppo", "late_explore", "minigrid", {"frames": str(top)}).config["frames"] == top


@pytest.fixture
def nothing_trains(monkeypatch):
    """Should a bad value be accepted after all, record the runs instead of training them."""
    started = []
    monkeypatch.setattr("igx.cli.run.execute", lambda registry, run_ids, *a, **k: started.append(run_ids) or 0)
    return started


@pytest.mark.parametrize("args, key", [
    (("--set", "max_grad_norm=-1"), "max_grad_norm"),
    (("--set", "max_grad_norm=0"), "max_grad_norm"),
    (("--set", "clip_eps=0"), "clip_eps"),
    (("--frames", "1180591620717411303424"), "frames"),
])
def test_out_of_range_values_on_the_command_line_exit_2_and_queue_nothing(igx_home, nothing_trains, args, key):
    result = igx("run", "--algo", "ppo", "--env", "late_explore", *args)
    assert result.exit_code == 2, result.output
    errors = [line for line in result.stderr.splitlines() if line.startswith("error: ")]
    assert len(errors) == 1 and f"{key} must" in errors[0], result.stderr
    assert "Traceback" not in result.output
    assert nothing_trains == []
    assert igx_json("ls", "--json") == []
