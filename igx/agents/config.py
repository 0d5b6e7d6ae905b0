"""Resolving a run's full configuration from defaults and a user's overrides (no torch here).

The resolved configuration is what the registry stores and what a worker trains from. Its group
hash covers everything that can change results and nothing else (not the seed, the number of
jobs, where it runs or how many threads it uses).
"""

from __future__ import annotations

import difflib
import hashlib
import json
import math
from dataclasses import dataclass

from igx.agents import spec
from igx.errors import ConfigError

# original-implementation.md §3.1 and §4 (the defaults that ran), keyed as `--set` accepts them.
TRAINING_DEFAULTS: dict[str, object] = {
    "frames": 2**20,
    "num_envs": 16,
    "steps_per_env": 128,
    "epochs": 4,
    "minibatch_size": 256,
    "lr": 1e-3,
    "adam_eps": 1e-8,
    "gamma": 0.99,
    "gae_lambda": 0.95,
    "clip_eps": 0.2,
    "max_grad_norm": 0.5,
    "eval_every": 8192,
    "eval_episodes": 512,
    "precision": "fp32",
}
# Per environment family (decisions.md "Models", "Settled details → ViZDoom" and "Evaluation"):
# the width of the feed-forward networks; ViZDoom's recurrent defaults (the authors' recorded best:
# 2^21 frames, LSTM with truncated BPTT over 64 steps, Adam 1e-4) and its evaluation schedule, run
# on a pool of 16 engines, 8 episodes each (every episode counted, none cut short: no bias).
FAMILY_DEFAULTS: dict[str, dict[str, object]] = {
    "minigrid": {"hidden_size": 256, "eval_pool": 0},
    "graph": {"hidden_size": 64, "eval_pool": 0},
    "vizdoom": {"frames": 2**21, "lr": 1e-4, "recurrence": 64, "eval_every": 65536, "eval_episodes": 128,
                "eval_pool": 16},
}
CHOICES = {"precision": ("fp32", "bf16")}
POSITIVE_KEYS = {
    "frames", "num_envs", "steps_per_env", "epochs", "minibatch_size", "lr", "adam_eps",
    "eval_every", "eval_episodes", "hidden_size", "recurrence",
}
UNIT_INTERVAL_KEYS = {"gamma", "gae_lambda"}
# decisions.md "batching": seeds of one group a worker trains together by default. Feed-forward
# families learn in one stacked pass (igx.agents.together); 10 seeds (the paper's count) was the
# fastest in `igx bench`. ViZDoom's recurrent networks learn one seed after another, so grouping
# them buys nothing and multiplies the engines in one process: one seed a worker.
DEFAULT_BATCH_SEEDS = 10
STACKED_FAMILIES = ("minigrid", "graph")
CHECKPOINT_EVERY_UPDATES = 10  # decisions.md: checkpoint every 10 updates, at stops and at the end


@dataclass(frozen=True)
class Resolved:
    config: dict
    group: str
    notices: tuple[str, ...]


def defaults_for(algo: spec.Algorithm, family: str) -> dict[str, object]:
    return {**TRAINING_DEFAULTS, **FAMILY_DEFAULTS.get(family, {}), **spec.coefficients_of(algo, family)}


def frames_per_update(algo: spec.Algorithm, config: dict) -> int:
    """Frames one update consumes: every collecting stream gathers num_envs x steps_per_env."""
    collecting = spec.concurrent_streams(algo)
    return int(config["num_envs"]) * int(config["steps_per_env"]) * collecting


def parse_overrides(pairs: list[str]) -> dict[str, str]:
    """`key=value` strings from repeated `--set` options."""
    out: dict[str, str] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set expects key=value, got {pair!r}")
        out[key.strip()] = value.strip()
    return out


def coerce(key: str, raw: object, default: object) -> object:
    """Convert an override to the type of its default, with a message naming what is valid."""
    try:
        if isinstance(default, bool):
            text = str(raw).lower()
            if text not in ("true", "false", "1", "0"):
                raise ValueError
            return text in ("true", "1")
        if isinstance(default, int):
            value = float(raw)
            if not value.is_integer():
                raise ValueError
            return int(value)
        if isinstance(default, float):
            value = float(raw)
            if not math.isfinite(value):
                raise ValueError
            return value
    except (TypeError, ValueError):
        kind = type(default).__name__
        raise ConfigError(f"{key}={raw!r} is not a valid {kind} (default {default!r})") from None
    value = str(raw)
    if key in CHOICES and value not in CHOICES[key]:
        raise ConfigError(f"{key}={value!r} is not one of {', '.join(CHOICES[key])}")
    return value


def validate(config: dict) -> None:
    for key in POSITIVE_KEYS & set(config):
        if config[key] <= 0:
            raise ConfigError(f"{key} must be positive, got {config[key]!r}")
    for key in UNIT_INTERVAL_KEYS:
        if not 0.0 <= config[key] <= 1.0:
            raise ConfigError(f"{key} must lie in [0, 1], got {config[key]!r}")
    batch = config["num_envs"] * config["steps_per_env"]
    if config["minibatch_size"] > batch:
        raise ConfigError(
            f"minibatch_size={config['minibatch_size']} exceeds one rollout "
            f"(num_envs x steps_per_env = {batch})"
        )
    validate_recurrence(config)
    pool = config["eval_pool"]
    if pool < 0 or (pool and config["eval_episodes"] % pool):
        raise ConfigError(f"eval_episodes={config['eval_episodes']} must be a multiple of eval_pool={pool} "
                          "(0: one evaluation env per episode)")


def validate_recurrence(config: dict) -> None:
    recurrence = config.get("recurrence")
    if recurrence is None:
        return
    for key in ("steps_per_env", "minibatch_size"):
        if config[key] % recurrence:
            raise ConfigError(f"{key}={config[key]} must be a multiple of recurrence={recurrence} "
                              "(sequences for truncated backpropagation through time)")


def default_batch_for_env(env_id: str) -> int:
    """Seeds of one group a worker takes together when the user did not say (--batch-seeds)."""
    import environments

    return DEFAULT_BATCH_SEEDS if environments.get_env_info(env_id).family in STACKED_FAMILIES else 1


def round_up(value: int, step: int) -> int:
    return -(-value // step) * step


def apply_rounding(algo: spec.Algorithm, config: dict) -> list[str]:
    """decisions.md: frames round up to whole updates, eval_every to a multiple of the update."""
    notices = []
    unit = frames_per_update(algo, config)
    for key in ("frames", "eval_every"):
        rounded = round_up(int(config[key]), unit)
        if rounded != config[key]:
            notices.append(f"{key} rounded up from {config[key]} to {rounded} (whole updates of {unit} frames)")
            config[key] = rounded
    return notices


def group_hash(config: dict) -> str:
    """Hash of everything that can change results: the whole resolved config but the seed."""
    material = {k: v for k, v in config.items() if k != "seed"}
    text = json.dumps(material, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def resolve(algo_id: str, env_id: str, family: str, overrides: dict[str, object]) -> Resolved:
    """The full configuration of a run (without its seed) and its group hash.

    `algo_id` and `env_id` must already be canonical; `overrides` maps config keys to raw values
    (strings from the command line, or typed values).
    """
    algo = spec.get_algorithm(algo_id)
    config: dict = {"algo": algo.id, "env": env_id, **defaults_for(algo, family)}
    for key, raw in overrides.items():
        if key not in config or key in ("algo", "env"):
            raise ConfigError(unknown_key_message(key, config))
        config[key] = coerce(key, raw, config[key])
    validate(config)
    notices = apply_rounding(algo, config)
    return Resolved(config=config, group=group_hash(config), notices=tuple(notices))


def unknown_key_message(key: str, config: dict) -> str:
    valid = sorted(k for k in config if k not in ("algo", "env"))
    close = difflib.get_close_matches(key, valid, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return f"unknown configuration key {key!r}{hint}; valid keys: {', '.join(valid)}"
