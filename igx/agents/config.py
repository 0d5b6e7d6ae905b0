"""Resolving a run's full configuration from defaults and a user's overrides (no torch here).

The resolved configuration is what the registry stores and what a worker trains from, parsed
once into typed `igx.agents.settings.Settings` (`Resolved.settings`, `Trainer.settings`). Its group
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
from igx.agents.settings import Settings
from igx.errors import ConfigError

# The defaults that ran in the authors' code (docs/reference.md "Training defaults"), keyed as
# `--set` accepts them.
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
    "eval_every": 8192,  # plus frame 0 and the last frame: igx.agents.loop.evaluation_due
    "eval_episodes": 512,
    "precision": "fp32",
}
# Per environment family (docs/decisions.md "ViZDoom training defaults" and "Evaluation defaults
# per family"):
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
# Seeds of one group a worker trains together by default (docs/decisions.md "Seeds of a group train
# together"). Feed-forward families learn in one stacked pass (igx.agents.group); 10 seeds (the
# paper's count) was the fastest in `igx bench`. ViZDoom's recurrent networks learn one seed after
# another, so grouping them buys nothing and multiplies the engines in one process: one seed a worker.
DEFAULT_BATCH_SEEDS = 20  # runs a worker trains together: docs/decisions.md "Runs of one algorithm on several maps train together"
STACKED_FAMILIES = ("minigrid", "graph")
# families whose environments all give the learner one observation and action space, hence one
# network shape: their runs of one configuration but the map can learn in one stack
SHARED_NETWORK_FAMILIES = ("minigrid",)
CHECKPOINT_EVERY_UPDATES = 10  # and at stops and at the end: docs/decisions.md "Checkpoints"


@dataclass(frozen=True)
class Range:
    """The values one numeric key may take: each bound closed unless marked open, None for none."""

    low: int | float | None
    high: int | float | None
    why: str  # what the key means, so the message says why the bound is there
    low_open: bool = False
    high_open: bool = False

    def holds(self, value: int | float) -> bool:
        above = self.low is None or value > self.low or (value == self.low and not self.low_open)
        below = self.high is None or value < self.high or (value == self.high and not self.high_open)
        return above and below

    def describe(self) -> str:
        """'be positive', 'be >= 0', 'lie in (0, 1]', 'be positive and at most 1024' (a count)."""
        if self.low == 0 and self.low_open and self.high is None:
            return "be positive"
        if isinstance(self.low, int) and isinstance(self.high, int) and self.low == 1 and not self.low_open:
            return f"be positive and at most {self.high}"
        if self.high is None:
            return f"be {'>' if self.low_open else '>='} {self.low}"
        if self.low is None:
            return f"be {'<' if self.high_open else '<='} {self.high}"
        return f"lie in {'(' if self.low_open else '['}{self.low}, {self.high}{')' if self.high_open else ']'}"


def count(high: int, why: str) -> Range:
    return Range(1, high, why)


def positive(why: str, high: float | None = None) -> Range:
    return Range(0, high, why, low_open=True)


def term_weight(why: str) -> Range:
    """The coefficient of a loss term (minimised) or a reward term (maximised): a negative one turns it around."""
    return Range(0, None, why)


MAX_FRAMES = 2**40  # the registry stores frame counts as int64: room to spare, and a typo like 1e21 is refused
MAX_EVAL_EPISODES = 2**20
MAX_ENVS = 2**12  # environments of one stream in one process (ViZDoom: an engine each)
MAX_STEPS_PER_ENV = 2**14  # with MAX_ENVS, a rollout of 2**26 samples held in memory: already tens of GB
# Every numeric key of every algorithm's resolved configuration (training defaults, family defaults,
# the coefficients of igx.agents.spec), checked after coercion and again after rounding. A numeric
# key missing here is a bug: tests/agents/test_config_ranges.py fails for it.
RANGES: dict[str, Range] = {
    "frames": count(MAX_FRAMES, "training frames per run; 2**40 fits the registry's int64 with room"),
    "eval_every": count(MAX_FRAMES, "frames between evaluations; 2**40 fits the registry's int64 with room"),
    "eval_episodes": count(MAX_EVAL_EPISODES, "episodes per evaluation"),
    "eval_pool": Range(0, MAX_EVAL_EPISODES, "evaluation environments stepped together; 0: one per episode"),
    "num_envs": count(MAX_ENVS, "environments per stream in one process"),
    "steps_per_env": count(MAX_STEPS_PER_ENV, "rollout length per environment"),
    "epochs": count(2**10, "passes over each rollout"),
    "minibatch_size": count(MAX_ENVS * MAX_STEPS_PER_ENV, "samples per gradient step, at most one rollout"),
    "recurrence": count(MAX_STEPS_PER_ENV, "steps per truncated-BPTT sequence; it divides steps_per_env"),
    "hidden_size": count(2**14, "width of the feed-forward layers; 2**14 squared is already 2**28 weights"),
    "lr": positive("Adam's step size; above 1 is a typo such as 1e3 for 1e-3", high=1),
    "adam_eps": positive("Adam divides by sqrt(v) + eps: 0 can divide by zero, 1 already damps every step",
                         high=1),
    "gamma": Range(0, 1, "the discount factor"),
    "gae_lambda": Range(0, 1, "GAE's mix of one-step and Monte-Carlo returns"),
    "clip_eps": positive("PPO's clip range: 0 leaves no trust region, and past 1 the lower clip 1 - eps "
                         "is below every ratio", high=1),
    "max_grad_norm": positive("gradient-norm clipping bound: 0 zeroes every update, a negative one "
                              "reverses it into gradient ascent"),
    # Coefficients (igx.agents.spec). Loss terms are minimised and reward terms maximised, each
    # written so that its weight is positive (terms.py: the entropy bonus is -H, the expert's
    # log-probability a penalty on cross-entropy); a negative weight would learn the opposite.
    "policy_coef": term_weight("weight of the PPO clipped objective"),
    "value_coef": term_weight("weight of the clipped value loss"),
    "entropy_coef": term_weight("weight of the entropy bonus, written -H"),
    "expert_coef": term_weight("weight of the cross-entropy to the expert"),
    "aux_coef": term_weight("weight of ADVISOR's auxiliary-head cross-entropy"),
    "follower_ce_coef": term_weight("weight of ELF's gated soft cross-entropy to the follower"),
    "true_reward_coef": term_weight("weight of the environment reward"),
    "n_distill_reward_coef": term_weight("weight of log pi(a_E) in N-Distill's reward"),
    "cosil_coef": term_weight("weight of log pi(a_E) in COSIL's reward"),
    "matching_coef": term_weight("reward for matching the expert, its negative for not matching"),
    "shaping_coef": term_weight("weight of ELF's follower-value shaping reward"),
    "advisor_alpha": Range(0, None, "ADVISOR's w = pi_aux(a_E)^alpha: 0 is pure imitation, a negative one "
                                    "makes w > 1 and PPO's weight 1 - w negative"),
    # A follower value, in return units: igx's returns lie within a few units of 0 (ViZDoom death
    # -2 and exit +2, Minigrid [0, 1], the graphs' step cost of 0.01), so beyond 10 it is a typo.
    "winning_threshold": Range(-10, 10, "ELF's gate on the follower's value, in return units"),
    "distill_fraction": Range(0, 1, "share of the frames spent distilling: 0 is PPO, 1 Teacher Distill"),
}


@dataclass(frozen=True)
class Resolved:
    config: dict  # what the registry stores
    group: str
    notices: tuple[str, ...]

    @property
    def settings(self) -> Settings:
        """The configuration typed, as training reads it (a trainer parses its row the same way)."""
        return Settings.of(self.config)


def defaults_for(algo: spec.Algorithm, family: str) -> dict[str, object]:
    return {**TRAINING_DEFAULTS, **FAMILY_DEFAULTS.get(family, {}), **spec.coefficients_of(algo, family)}


def frames_per_update(algo: spec.Algorithm, config: dict) -> int:
    """Frames one update consumes: every collecting stream gathers num_envs x steps_per_env."""
    collecting = spec.concurrent_streams(algo)
    return config["num_envs"] * config["steps_per_env"] * collecting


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


def is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def check_range(key: str, value: int | float, given: object) -> None:
    """ConfigError naming the key, its range and the value given, unless `value` is in range."""
    if key not in RANGES:  # a bug, not a user error: every numeric key declares its range
        raise LookupError(f"configuration key {key!r} has no declared range in igx.agents.config.RANGES")
    valid = RANGES[key]
    if not valid.holds(value):
        raise ConfigError(f"{key} must {valid.describe()} ({valid.why}), got {given}")


def validate(config: dict, given: dict | None = None) -> None:
    """Every numeric key within its range, then the checks that relate keys to one another."""
    for key, value in config.items():
        if is_number(value):
            check_range(key, value, (given or {}).get(key, value))
    batch = config["num_envs"] * config["steps_per_env"]
    if config["minibatch_size"] > batch:
        raise ConfigError(
            f"minibatch_size={config['minibatch_size']} exceeds one rollout "
            f"(num_envs x steps_per_env = {batch})"
        )
    validate_recurrence(config)
    pool = config["eval_pool"]
    if pool and config["eval_episodes"] % pool:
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
    """Runs a worker takes together when the user did not say (--batch-seeds)."""
    import environments

    return DEFAULT_BATCH_SEEDS if environments.get_env_info(env_id).family in STACKED_FAMILIES else 1


def round_up(value: int, step: int) -> int:
    return -(-value // step) * step


def apply_rounding(algo: spec.Algorithm, config: dict) -> list[str]:
    """Frames round up to whole updates, eval_every to a multiple of the update (docs/decisions.md
    "Frames round up to whole updates")."""
    notices = []
    unit = frames_per_update(algo, config)
    for key in ("frames", "eval_every"):
        rounded = round_up(config[key], unit)
        if rounded != config[key]:
            # rounding up may cross the upper bound (2**40 is no multiple of 3 x 128 frames)
            check_range(key, rounded, f"{config[key]}, which rounds up to {rounded} (whole updates of {unit} frames)")
            notices.append(f"{key} rounded up from {config[key]} to {rounded} (whole updates of {unit} frames)")
            config[key] = rounded
    return notices


def group_hash(config: dict) -> str:
    """Hash of everything that can change results: the whole resolved config but the seed."""
    material = {k: v for k, v in config.items() if k != "seed"}
    text = json.dumps(material, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def batch_key(config: dict) -> str | None:
    """What runs of several groups must share to train in one stack, in lockstep: their whole
    configuration but the seed and the map, in a family whose maps share one network shape
    (Minigrid). None for any other configuration (the graph examples' networks differ in shape,
    ViZDoom's are not stacked, a stored configuration may name no known environment): its runs
    train with their own group's seeds only. The results of a run do not depend on it: a run
    trains to the same bits alone, with its group's other seeds and with other maps' runs
    (docs/decisions.md "Runs of one algorithm on several maps train together")."""
    import environments

    env = config.get("env")
    try:
        family = environments.get_env_info(env).family if isinstance(env, str) else None
    except environments.UnknownEnvironment:
        family = None
    if family not in SHARED_NETWORK_FAMILIES:
        return None
    material = {k: v for k, v in config.items() if k != "seed"}
    material["env"] = f"{family}:*"
    return group_hash(material)


def lockstep_key(config: dict) -> str:
    """The key of the runs that can update together: the batch key, else the group hash."""
    return batch_key(config) or group_hash(config)


def resolve(algo_id: str, env_id: str, family: str, overrides: dict[str, object]) -> Resolved:
    """The full configuration of a run (without its seed) and its group hash.

    `algo_id` and `env_id` must already be canonical; `overrides` maps config keys to raw values
    (strings from the command line, or typed values). Every numeric key must lie in its RANGES
    entry, before and after rounding; a ConfigError names the key, its range and the value given.
    """
    algo = spec.get_algorithm(algo_id)
    config: dict = {"algo": algo.id, "env": env_id, **defaults_for(algo, family)}
    for key, raw in overrides.items():
        if key not in config or key in ("algo", "env"):
            raise ConfigError(unknown_key_message(key, config))
        config[key] = coerce(key, raw, config[key])
    validate(config, given=overrides)
    notices = apply_rounding(algo, config)
    return Resolved(config=config, group=group_hash(config), notices=tuple(notices))


def unknown_key_message(key: str, config: dict) -> str:
    valid = sorted(k for k in config if k not in ("algo", "env"))
    close = difflib.get_close_matches(key, valid, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return f"unknown configuration key {key!r}{hint}; valid keys: {', '.join(valid)}"
