"""``GraphVecEnv``: N copies of one graph example stepped as arrays (the ``VecEnv`` contract of
``environments.base``).

Env i owns ``make_generator(seeds[i])`` and draws its X with the same call as the gymnasium env, so
``GraphVecEnv(id, [s])`` replays ``gymnasium.make(gym_id).reset(seed=s)`` exactly, episode after
episode (an ended episode resets in the same step, drawing its next X from the same generator).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from environments.base import Seed, checked_actions, checked_envs, make_generator
from environments.graph import dynamics
from environments.graph.examples import MAX_STEPS, NUM_ACTIONS, START_NODE, get_example

OBSERVATION_KEYS = ("node", "knowledge", "expert", "step")


class GraphVecEnv:
    num_actions = NUM_ACTIONS
    max_steps = MAX_STEPS
    observation_keys = OBSERVATION_KEYS

    def __init__(self, example_id: str, seeds: Sequence[Seed]):
        if len(seeds) == 0:
            raise ValueError("GraphVecEnv needs at least one seed")
        self.example_id = example_id
        self.example = get_example(example_id)
        self.num_envs = len(seeds)
        self.num_nodes = self.example.num_nodes  # sizes the learner's one-hot input
        self._generators = [make_generator(seed) for seed in seeds]
        self._node = np.full(self.num_envs, START_NODE, dtype=np.int64)
        self._knowledge = np.zeros(self.num_envs, dtype=np.int64)
        self._x = np.zeros(self.num_envs, dtype=np.int64)
        self._step = np.zeros(self.num_envs, dtype=np.int64)
        self._all = np.arange(self.num_envs)

    def reset(self) -> dict[str, np.ndarray]:
        self._start_episodes(self._all)
        return self._observation(self._all)

    def step(self, actions: np.ndarray):
        return self._step_some(self._all, checked_actions(actions, self.num_envs, NUM_ACTIONS))

    def step_envs(self, envs: np.ndarray, actions: np.ndarray):
        """`step` for the envs `envs` only (increasing indices, (M,)); the others do not move."""
        envs = checked_envs(envs, self.num_envs)
        return self._step_some(envs, checked_actions(actions, len(envs), NUM_ACTIONS))

    def _step_some(self, envs: np.ndarray, actions: np.ndarray):
        moved = dynamics.step(self.example, self._node[envs], self._knowledge[envs], self._x[envs], actions)
        self._node[envs], self._knowledge[envs] = moved.node, moved.knowledge
        self._step[envs] += 1
        terminated = moved.terminated.copy()
        truncated = (self._step[envs] >= self.max_steps) & ~terminated
        final_obs = self._observation(envs)
        self._start_episodes(envs[terminated | truncated])
        info = {"final_obs": final_obs, "success": moved.success.copy()}
        return self._observation(envs), moved.reward.astype(np.float32), terminated, truncated, info

    def state_dict(self) -> dict[str, Any]:
        return {
            "example_id": self.example_id,
            "num_envs": self.num_envs,
            "node": self._node.copy(),
            "knowledge": self._knowledge.copy(),
            "x": self._x.copy(),
            "step": self._step.copy(),
            "generators": [generator.bit_generator.state for generator in self._generators],
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state["example_id"] != self.example_id or state["num_envs"] != self.num_envs:
            saved = f"{state['example_id']} x {state['num_envs']}"
            raise ValueError(f"a state of {saved} cannot load into {self.example_id} x {self.num_envs}")
        for name in ("node", "knowledge", "x", "step"):
            setattr(self, f"_{name}", np.array(state[name], dtype=np.int64))
        for generator, generator_state in zip(self._generators, state["generators"]):
            generator.bit_generator.state = generator_state

    def _start_episodes(self, envs: np.ndarray) -> None:
        """New episodes for `envs` (increasing): each draws its X from its own generator, in env order."""
        for i in envs:
            self._x[i] = dynamics.draw_hidden_x(self._generators[i])
        self._node[envs] = START_NODE
        self._knowledge[envs] = dynamics.initial_knowledge(self.example, self._x[envs])
        self._step[envs] = 0

    def _observation(self, envs: np.ndarray) -> dict[str, np.ndarray]:
        return {
            "node": self._node[envs],
            "knowledge": self._knowledge[envs],
            "expert": self.example.expert_action[self._x[envs], self._node[envs]].astype(np.int64),
            "step": self._step[envs],
        }
