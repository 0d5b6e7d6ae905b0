"""One step of a graph example, on numpy arrays (or scalars): the rule both env paths share.

The gymnasium env steps one episode with it and ``GraphVecEnv`` steps N at once, so the two agree
by construction on the transition itself; their tests check what differs between them (seeding,
truncation, the same-step reset).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from environments.graph.examples import GOAL_REWARD, START_NODE, STEP_COST, UNKNOWN, GraphExample


class Transition(NamedTuple):
    node: np.ndarray
    knowledge: np.ndarray
    reward: np.ndarray  # float64; the vectorised path casts to float32
    terminated: np.ndarray
    success: np.ndarray  # the paying terminal was entered


def step(example: GraphExample, node, knowledge, x, action) -> Transition:
    """Moves, charges the step, pays the rewarding terminal and reveals X where the new node shows it."""
    new_node = example.next_node[node, action]
    success = example.pays[x, new_node]
    reward = np.where(success, GOAL_REWARD - STEP_COST, -STEP_COST)
    new_knowledge = np.where(example.reveals[new_node], x, knowledge)
    return Transition(new_node, new_knowledge, reward, example.is_terminal[new_node], success)


def initial_knowledge(example: GraphExample, x):
    """What the agent knows at the start node: X if it reveals X (in none of the four does it)."""
    return np.where(example.reveals[START_NODE], x, UNKNOWN)


def draw_hidden_x(generator: np.random.Generator) -> int:
    """The episode's X ~ Uniform{0, 1}: the one draw a reset makes, identical on both env paths."""
    return int(generator.integers(2))
