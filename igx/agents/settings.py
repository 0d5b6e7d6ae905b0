"""A run's resolved configuration as typed, frozen settings (no torch here).

The registry stores the resolved configuration as a plain dict (`igx.agents.config.resolve`
checks its ranges and rounds it); training reads it through `Settings`, parsed once when a
trainer is built, so that no part of an update converts a configuration value itself.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from types import MappingProxyType
from typing import Mapping

NOT_SETTINGS = ("seed",)  # a run's seed travels beside its settings: the group's seeds share them


@dataclass(frozen=True)
class Settings:
    """Every key of a resolved configuration, typed: the training keys as fields, the algorithm's
    coefficients (the keys named by `igx.agents.spec` terms and windows) as one mapping."""

    algo: str
    env: str
    frames: int
    num_envs: int
    steps_per_env: int
    epochs: int
    minibatch_size: int
    lr: float
    adam_eps: float
    gamma: float
    gae_lambda: float
    clip_eps: float
    max_grad_norm: float
    eval_every: int
    eval_episodes: int
    eval_pool: int  # 0: one evaluation environment per episode
    precision: str
    coefficients: Mapping[str, float]
    hidden_size: int = 0  # 0: the family's network has no such width (ViZDoom's recurrent one)
    recurrence: int = 1  # steps per truncated-BPTT sequence; 1: feed-forward, one step a row

    @property
    def eval_envs(self) -> int:
        """Evaluation environments stepped together."""
        return self.eval_pool or self.eval_episodes

    @classmethod
    def of(cls, config: Mapping[str, object]) -> "Settings":
        """The settings of a resolved configuration (as `resolve` returns it or the registry holds it)."""
        typed: dict[str, object] = {}
        coefficients: dict[str, float] = {}
        kinds = {f.name: f.type for f in fields(cls) if f.name != "coefficients"}
        for key, value in config.items():
            if key in NOT_SETTINGS:
                continue
            if key in kinds:
                typed[key] = {"int": int, "float": float, "str": str}[kinds[key]](value)
            elif isinstance(value, (int, float)) and not isinstance(value, bool):
                coefficients[key] = float(value)
            else:  # a bug, not a user error: resolve writes only numbers beside the fields
                raise LookupError(f"configuration key {key!r}={value!r} is neither a setting nor a coefficient")
        return cls(**typed, coefficients=MappingProxyType(coefficients))

    def window(self, bounds: tuple[float | str, float | str]) -> tuple[float, float]:
        """A stream's window of the frame budget; a bound that is a str names a coefficient."""
        return tuple(b if isinstance(b, float) else self.coefficients[b] for b in bounds)
