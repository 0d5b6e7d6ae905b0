"""``VizdoomVecEnv``: N Monster Room engines in this process, stepped one after another.

Each env i owns a ``numpy.random.Generator`` built from ``seeds[i]`` (``environments.base``), a
ViZDoom engine (a child process) and a ``MonsterRoomEpisode``: the same code the gymnasium env runs,
so both paths give the same episodes for the same seeds (a replay test checks it step by step).
Ended episodes restart in the same step; ``info["final_obs"]`` keeps their last observation and
``info["success"]`` says whether the exit was used.

Observations: ``image`` uint8 (N, 1, 84, 84), ``expert`` int64 (N,), ``step`` int64 (N,).

``engine_core`` pins every engine process to that CPU core (see ``game.DoomRoom``); the caller's
own affinity is left alone. ``python -m environments.vizdoom.bench`` measures the effect.

**state_dict / load_state_dict.** ViZDoom cannot snapshot an engine mid-episode, so the state
holds, per env, its generator state and the in-progress episode's *recipe*: the monster side, the
engine seed, and the actions taken so far (at most 71). ``load_state_dict`` restores the generators
and then, per env:

* ``replay=True`` (default): restarts the episode with the same side and engine seed and takes the
  recorded actions again, rebuilding the engine, the expert's pushed flags, the position history
  and the step count. This is exact (same observations, rewards and endings from then on as an
  uninterrupted run) as long as the engine is deterministic for a seed and an action sequence,
  which the tests check: a restored env continues step for step (frames included) after a cut
  taken just as Cyberdemons wake up, and two engines given one seed and one action sequence
  produce the same frames. Cost: up to 71 engine steps per env at load time.
* ``replay=False``: restarts the in-progress episodes at step 0 with the same side and engine
  seed, and drops their recorded actions. Exact: every later episode start (side, engine seed),
  since the generators are restored. Not exact: the restarted episodes themselves, which begin
  again instead of continuing, so the run diverges from an uninterrupted one (a trainer that
  checkpoints at rollout boundaries then discards the partial episodes).

Either way the observation to continue from is ``current_obs()``.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from environments.base import Seed, checked_actions, checked_envs, make_generator
from environments.vizdoom.episode import EpisodeStart, MonsterRoomEpisode, draw_episode_start
from environments.vizdoom.game import DoomRoom
from environments.vizdoom.names import NUM_ACTIONS, resolve_vizdoom_id
from environments.vizdoom.rules import MAX_STEPS
from environments.vizdoom.wad import wad_path

OBSERVATION_KEYS = ("image", "expert", "step")


class VizdoomVecEnv:
    """``environments.base.VecEnv`` over one Monster Room (``env_id``: igx id or gymnasium id)."""

    num_actions = NUM_ACTIONS
    max_steps = MAX_STEPS
    observation_keys = OBSERVATION_KEYS

    def __init__(self, env_id: str, seeds: Sequence[Seed], engine_core: int | None = None):
        self.env_id = resolve_vizdoom_id(env_id)
        self.num_envs = len(seeds)
        self.rngs = [make_generator(seed) for seed in seeds]
        wad = wad_path(self.env_id)
        self.rooms = [DoomRoom(wad, engine_core=engine_core) for _ in seeds]
        self.episodes = [MonsterRoomEpisode(self.env_id, room) for room in self.rooms]
        self._obs: list[dict[str, Any] | None] = [None] * self.num_envs
        self._all = np.arange(self.num_envs)

    # -- the VecEnv protocol --------------------------------------------------------------------------

    def reset(self) -> dict[str, np.ndarray]:
        for i in range(self.num_envs):
            self._begin(i, draw_episode_start(self.rngs[i]))
        return self.current_obs()

    def step(self, actions: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        return self._step_some(self._all, checked_actions(actions, self.num_envs, NUM_ACTIONS))

    def step_envs(self, envs: np.ndarray, actions: np.ndarray):
        """`step` for the engines `envs` only (increasing indices, (M,)); the others do not tic."""
        envs = checked_envs(envs, self.num_envs)
        return self._step_some(envs, checked_actions(actions, len(envs), NUM_ACTIONS))

    def _step_some(self, envs: np.ndarray, actions: np.ndarray):
        m = len(envs)
        reward = np.zeros(m, dtype=np.float32)
        terminated, truncated, success = (np.zeros(m, dtype=bool) for _ in range(3))
        final: list[dict[str, Any]] = []
        for row, i in enumerate(envs.tolist()):
            result = self.episodes[i].step(int(actions[row]))
            reward[row], terminated[row], truncated[row], success[row] = (
                result.reward, result.terminated, result.truncated, result.success)
            final.append(result.obs)
            if result.terminated or result.truncated:
                self._begin(i, draw_episode_start(self.rngs[i]))
            else:
                self._obs[i] = result.obs
        info = {"final_obs": _stack(final), "success": success}
        return _stack([self._obs[i] for i in envs.tolist()]), reward, terminated, truncated, info

    def state_dict(self) -> dict[str, Any]:
        """Generator states and each in-progress episode's side, engine seed and actions (module doc)."""
        return {
            "env_id": self.env_id,
            "num_envs": self.num_envs,
            "rng_states": [rng.bit_generator.state for rng in self.rngs],
            "episodes": [_episode_state(episode) for episode in self.episodes],
        }

    def load_state_dict(self, state: dict[str, Any], replay: bool = True) -> None:
        """Restore ``state_dict()``; in-progress episodes are replayed (exact) or restarted (module doc)."""
        if state["env_id"] != self.env_id or state["num_envs"] != self.num_envs:
            raise ValueError(f"state of {state['env_id']} x{state['num_envs']} cannot load into "
                             f"{self.env_id} x{self.num_envs}")
        for rng, rng_state in zip(self.rngs, state["rng_states"], strict=True):
            rng.bit_generator.state = rng_state
        for i, saved in enumerate(state["episodes"]):
            if saved is None:
                self._obs[i] = None
                continue
            start = EpisodeStart(side=int(saved["side"]), engine_seed=int(saved["engine_seed"]))
            actions = [int(a) for a in saved["actions"]] if replay else []
            self._obs[i] = self.episodes[i].replay(start, actions)

    # -- helpers --------------------------------------------------------------------------------------

    def current_obs(self) -> dict[str, np.ndarray]:
        """The observation every env is at now (after ``reset``, ``step`` or ``load_state_dict``)."""
        if any(obs is None for obs in self._obs):
            raise RuntimeError("reset() first: some envs have no episode")
        return _stack(self._obs)

    def episode_starts(self) -> list[EpisodeStart | None]:
        """Each env's in-progress episode start (monster side and engine seed)."""
        return [episode.history.start if episode.history else None for episode in self.episodes]

    def close(self) -> None:
        for room in self.rooms:
            room.close()

    def _begin(self, i: int, start: EpisodeStart) -> None:
        self._obs[i] = self.episodes[i].begin(start)


def _episode_state(episode: MonsterRoomEpisode) -> dict[str, Any] | None:
    history = episode.history
    if history is None:
        return None
    return {"side": history.start.side, "engine_seed": history.start.engine_seed,
            "actions": np.asarray(history.actions, dtype=np.int64)}


def _stack(observations: list[dict[str, Any]]) -> dict[str, np.ndarray]:
    return {
        "image": np.stack([obs["image"] for obs in observations]),
        "expert": np.array([obs["expert"] for obs in observations], dtype=np.int64),
        "step": np.array([obs["step"] for obs in observations], dtype=np.int64),
    }
