"""A graph example as a gymnasium environment (ids ``igx/GraphExample1-v0`` ... ``igx/GraphExample4-v0``).

Observation (``Dict``): ``node`` (the agent's node, A = 0), ``knowledge`` (X once revealed, else
``UNKNOWN`` = 2), ``expert`` (the privileged expert's action now, computed knowing X), ``step``
(steps taken). Three actions: "take successor i". Rules in ``environments.graph.examples``.

An episode that enters a terminal on its 20th step is terminated, not truncated: truncation means
"cut off by the time limit", and bootstrapping through a terminal would be wrong.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from environments.base import checked_action
from environments.graph import dynamics
from environments.graph.examples import MAX_STEPS, NUM_ACTIONS, START_NODE, UNKNOWN, GraphExample, get_example


def observation_space(example: GraphExample) -> spaces.Dict:
    return spaces.Dict(
        {
            "node": spaces.Discrete(example.num_nodes),
            "knowledge": spaces.Discrete(3),
            "expert": spaces.Discrete(NUM_ACTIONS),
            "step": spaces.Discrete(MAX_STEPS + 1),
        }
    )


class GraphExampleEnv(gym.Env):
    metadata = {"render_modes": ["ansi"], "render_fps": 1}

    def __init__(self, example_id: str = "example_1", render_mode: str | None = None):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'ansi', got {render_mode!r}")
        self.example = get_example(example_id)
        self.max_steps = MAX_STEPS
        self.render_mode = render_mode
        self.action_space = spaces.Discrete(NUM_ACTIONS)
        self.observation_space = observation_space(self.example)
        self._node, self._knowledge, self._x, self._step = START_NODE, UNKNOWN, 0, 0
        self._episode_over = True  # until the first reset: stepping now is an error, not a no-op

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._x = dynamics.draw_hidden_x(self.np_random)
        self._node = START_NODE
        self._knowledge = int(dynamics.initial_knowledge(self.example, self._x))
        self._step = 0
        self._episode_over = False
        return self._observation(), {}

    def step(self, action):
        action = checked_action(action, self._episode_over, NUM_ACTIONS)
        moved = dynamics.step(self.example, self._node, self._knowledge, self._x, action)
        self._node, self._knowledge = int(moved.node), int(moved.knowledge)
        self._step += 1
        terminated = bool(moved.terminated)
        truncated = self._step >= self.max_steps and not terminated
        self._episode_over = terminated or truncated
        return self._observation(), float(moved.reward), terminated, truncated, {"success": bool(moved.success)}

    def render(self) -> str | None:
        if self.render_mode != "ansi":
            return None
        known = "?" if self._knowledge == UNKNOWN else str(self._knowledge)
        name = self.example.node_names[self._node]
        return f"{self.example.paper_name}: node {name}, knowledge {known}, step {self._step} (X = {self._x})\n"

    def _observation(self) -> dict[str, int]:
        return {
            "node": self._node,
            "knowledge": self._knowledge,
            "expert": int(self.example.expert_action[self._x, self._node]),
            "step": self._step,
        }
