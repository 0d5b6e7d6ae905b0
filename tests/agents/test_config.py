"""Configuration resolution: defaults, overrides, rounding, group hash, errors."""

import pytest

from igx.agents.config import group_hash, parse_overrides, resolve
from igx.errors import ConfigError


def test_defaults_are_the_papers():
    resolved = resolve("ppo", "late_explore", "minigrid", {})
    c = resolved.config
    assert (c["frames"], c["num_envs"], c["steps_per_env"], c["epochs"], c["minibatch_size"]) == (2**20, 16, 128, 4, 256)
    assert (c["lr"], c["clip_eps"], c["gamma"], c["gae_lambda"], c["max_grad_norm"]) == (1e-3, 0.2, 0.99, 0.95, 0.5)
    assert (c["value_coef"], c["entropy_coef"], c["eval_every"], c["eval_episodes"]) == (0.5, 0.01, 8192, 512)
    assert c["hidden_size"] == 256
    assert resolve("ppo", "example_1", "graph", {}).config["hidden_size"] == 64


def test_frames_and_eval_every_round_up_to_whole_updates_with_a_notice():
    resolved = resolve("ppo", "late_explore", "minigrid", {"frames": "5000", "eval_every": "3000"})
    assert resolved.config["frames"] == 6144 and resolved.config["eval_every"] == 4096
    assert len(resolved.notices) == 2 and "rounded up" in resolved.notices[0]


def test_group_hash_ignores_the_seed_only():
    config = resolve("ppo", "late_explore", "minigrid", {}).config
    assert group_hash({**config, "seed": 1}) == group_hash({**config, "seed": 7})
    assert group_hash({**config, "lr": 5e-4}) != group_hash(config)


@pytest.mark.parametrize("overrides, fragment", [
    ({"learning_rate": "1"}, "unknown configuration key 'learning_rate'"),
    ({"lr": "fast"}, "lr='fast' is not a valid float"),
    ({"epochs": "2.5"}, "epochs='2.5' is not a valid int"),
    ({"frames": "0"}, "frames must be positive"),
    ({"gamma": "1.5"}, "gamma must lie in [0, 1]"),
    ({"precision": "fp8"}, "precision='fp8' is not one of fp32"),
    ({"minibatch_size": "4096"}, "exceeds one rollout"),
])
def test_bad_overrides_say_what_is_wrong(overrides, fragment):
    with pytest.raises(ConfigError) as info:
        resolve("ppo", "late_explore", "minigrid", overrides)
    assert fragment in str(info.value)


def test_unknown_key_suggests_the_nearest():
    with pytest.raises(ConfigError, match="did you mean 'entropy_coef'"):
        resolve("ppo", "late_explore", "minigrid", {"entropy_cof": "0.1"})


def test_parse_overrides():
    assert parse_overrides(["lr=5e-4", " epochs = 2 "]) == {"lr": "5e-4", "epochs": "2"}
    with pytest.raises(ConfigError, match="key=value"):
        parse_overrides(["lr"])
