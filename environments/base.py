"""The contract every igx environment family fulfils (minigrid maps, graph examples, vizdoom rooms).

Two paths per environment:

* a gymnasium ``Env`` (registered ids such as ``igx/LateExplore-v0``) with a ``Dict`` observation, for
  anyone who wants a standard environment; and
* a vectorised ``VecEnv`` (``environments.make_vec``) that steps all N envs of a run as arrays, for
  training. Both paths give the same episode for the same seed (a test replays random actions
  through both).

Seeding: each of the N envs owns a ``numpy.random.Generator(PCG64(seed))`` built from the seed given
to ``make_vec`` (an ``int`` or a ``numpy.random.SeedSequence``); ``gymnasium``'s ``reset(seed=s)``
builds the same generator from an int, so ``make_vec(id, [s])`` and ``gymnasium.make(id).reset(seed=s)``
start identical episodes. No global RNG is used anywhere.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

Seed = int | np.random.SeedSequence


def make_generator(seed: Seed) -> np.random.Generator:
    """The one way an env instance turns its seed into its own generator."""
    return np.random.Generator(np.random.PCG64(seed))


class VecEnv(Protocol):
    """N environments stepped together. Arrays are numpy, leading dimension N.

    ``reset()`` resets every env (each from its own generator) and returns the observation dict.
    ``step(actions)`` takes an int64 array (N,) and returns ``(obs, reward, terminated, truncated, info)``:
    ``reward`` float32 (N,), ``terminated``/``truncated`` bool (N,). An env whose episode ended is
    reset in the same step: ``obs`` holds the next episode's first observation, and
    ``info["final_obs"]`` (a dict shaped like ``obs``) holds the last observation of the ended episode
    (meaningful where ``terminated | truncated``). ``info["success"]`` bool (N,) says whether an
    ended episode succeeded (minigrid: ``done`` next to the goal door; graph: the rewarding
    terminal entered).

    ``step_envs(envs, actions)`` steps only the envs at ``envs`` (int64 (M,), increasing), one
    action each, and returns the same five values with their M rows, in their order; the other envs
    do not move (their state and generators stay as they are). ``step(actions)`` is
    ``step_envs(arange(N), actions)``. An evaluation steps only the envs whose episodes it still
    waits for.

    ``state_dict()`` returns everything needed to continue exactly (grids, poses, counters, every
    generator's ``bit_generator.state``) as numpy arrays and plain Python values (int, float, bool,
    str, list, dict); ``load_state_dict`` restores it into an env built with the same id and N.
    """

    num_envs: int
    num_actions: int
    max_steps: int
    observation_keys: tuple[str, ...]

    def reset(self) -> dict[str, np.ndarray]: ...

    def step(self, actions: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]: ...

    def step_envs(self, envs: np.ndarray, actions: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]: ...

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...


@dataclass(frozen=True)
class EnvInfo:
    """One row of ``igx envs``: what an environment is and its exact reference values."""

    id: str  # igx id, e.g. "late_explore"
    paper_name: str  # e.g. "Late Explore"
    gym_id: str  # e.g. "igx/LateExplore-v0"
    family: str  # "minigrid" | "graph" | "vizdoom"
    max_steps: int
    size: str  # e.g. "9x9", or "4 nodes" for graph examples
    num_actions: int
    v_expert: float | None  # the expert's exact expected return
    v_agent_optimal: float | None  # agent-optimal upper bound (full memory); exact on graph examples
    aliases: tuple[str, ...] = field(default=())  # other gymnasium ids accepted for this env
    # ViZDoom has no exact values: the expert's measured success rate (Monte-Carlo) and its 95%
    # interval are the reference instead (docs/decisions.md "ViZDoom's reference line is the
    # expert's measured success").
    expert_success_rate: float | None = None
    expert_success_interval: tuple[float, float] | None = None

    @property
    def gap(self) -> float | None:
        if self.v_expert is None or self.v_agent_optimal is None:
            return None
        return self.v_expert - self.v_agent_optimal


def checked_actions(actions, num_envs: int, num_actions: int) -> np.ndarray:
    """`actions` as int64 (N,), checked before any env moves; a ValueError says what is valid."""
    valid = f"an integer array of shape ({num_envs},) with values in 0..{num_actions - 1}"
    try:
        array = np.asarray(actions)
    except ValueError:  # a ragged nesting
        raise ValueError(f"actions must be {valid}, got {actions!r}") from None
    if array.dtype.kind not in "iu":  # floats would be truncated, bools taken for 0 and 1
        raise ValueError(f"actions must be {valid}, got dtype {array.dtype}")
    if array.shape != (num_envs,):
        raise ValueError(f"actions must be {valid}, got shape {array.shape}")
    outside = array[(array < 0) | (array >= num_actions)]
    if outside.size:
        raise ValueError(f"actions must be {valid}, got {outside[0]}")
    return array.astype(np.int64)


def checked_envs(envs, num_envs: int) -> np.ndarray:
    """`envs` as int64 (M,): increasing env indices in 0..N-1, checked before any env moves; a
    ValueError says what is valid."""
    array = np.asarray(envs)
    if array.ndim != 1 or (array.size and array.dtype.kind not in "iu"):
        raise ValueError(f"envs must be {valid_envs(num_envs)}, got {envs!r}")
    array = array.astype(np.int64, copy=False)
    # an evaluation checks its rows at every step: two comparisons, no temporary arrays beyond them
    if array.size and (array[0] < 0 or array[-1] >= num_envs or bool((array[1:] <= array[:-1]).any())):
        raise ValueError(f"envs must be {valid_envs(num_envs)}, got {array.tolist()}")
    return array


def valid_envs(num_envs: int) -> str:
    return f"an increasing integer array of env indices in 0..{num_envs - 1}"


def checked_action(action, episode_over: bool, num_actions: int) -> int:
    """`action` as an int in 0..num_actions-1; a ValueError (and no change to the env) otherwise."""
    if episode_over:
        raise ValueError("the episode is over (or was never started): call reset() before step()")
    valid = f"an integer in 0..{num_actions - 1}"
    integral = isinstance(action, (int, np.integer)) and not isinstance(action, (bool, np.bool_))
    if isinstance(action, np.ndarray) and action.shape == () and action.dtype.kind in "iu":
        integral, action = True, action.item()
    if not integral:
        raise ValueError(f"action must be {valid}, got {action!r} ({type(action).__name__})")
    if not 0 <= action < num_actions:
        raise ValueError(f"action must be {valid}, got {action}")
    return int(action)
