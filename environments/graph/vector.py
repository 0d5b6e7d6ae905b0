"""``GraphVecEnv``: N copies of one graph example stepped as arrays (the ``VecEnv`` contract of
``environments.base``).

Env i owns ``make_generator(seeds[i])`` and draws its X with the same call as the gymnasium env, so
``GraphVecEnv(id, [s])`` replays ``gymnasium.make(gym_id).reset(seed=s)`` exactly, episode after
episode (an ended episode resets in the same step, drawing its next X from the same generator).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from environments.base import Seed, checked_actions, make_generator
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

    def reset(self) -> dict[str, np.ndarray]:
        self._start_episodes(np.ones(self.num_envs, dtype=bool))
        return self._observation()

    def step(self, actions: np.ndarray):
        actions = checked_actions(actions, self.num_envs, NUM_ACTIONS)
        moved = dynamics.step(self.example, self._node, self._knowledge, self._x, actions)
        self._node, self._knowledge = moved.node.astype(np.int64), moved.knowledge.astype(np.int64)
        self._step += 1
        terminated = moved.terminated.copy()
        truncated = (self._step >= self.max_steps) & ~terminated
        final_obs = self._observation()
        self._start_episodes(terminated | truncated)
        info = {"final_obs": final_obs, "success": moved.success.copy()}
        return self._observation(), moved.reward.astype(np.float32), terminated, truncated, info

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

    def _start_episodes(self, which: np.ndarray) -> None:
        """New episodes where ``which``: each env draws its X from its own generator, in env order."""
        for i in np.flatnonzero(which):
            self._x[i] = dynamics.draw_hidden_x(self._generators[i])
        self._node[which] = START_NODE
        self._knowledge[which] = dynamics.initial_knowledge(self.example, self._x[which])
        self._step[which] = 0

    def _observation(self) -> dict[str, np.ndarray]:
        return {
            "node": self._node.copy(),
            "knowledge": self._knowledge.copy(),
            "expert": self.example.expert_action[self._x, self._node].astype(np.int64),
            "step": self._step.copy(),
        }
