"""Exact values of the graph examples: the expert's return V_E and the agent-optimal return V*_L.

Both are undiscounted expected returns over X ~ Uniform{0, 1} under the rules of
``environments.graph.examples`` (step cost 0.01 including the step into a terminal, +1 for the
paying terminal, truncation after 20 steps).

V*_L is the best any agent policy achieves, whatever memory it has. Transitions do not depend on X,
so a history tells the agent about X only through whether it visited a revealing node: the pair
(node, knowledge), with belief 50/50 on X while ``knowledge`` is unknown and X known exactly after,
plus the step count (the horizon is finite) is a sufficient statistic. A backward dynamic program
over (step, node, knowledge) is therefore exact over all history-dependent policies.
"""

from __future__ import annotations

import numpy as np

from environments.graph import dynamics
from environments.graph.examples import MAX_STEPS, NUM_ACTIONS, START_NODE, UNKNOWN, GraphExample, get_example

KNOWLEDGE_STATES = (0, 1, UNKNOWN)


def expert_value(example_id: str) -> float:
    """V_E: the mean over X of the return of the expert's (deterministic) episode."""
    example = get_example(example_id)
    return float(np.mean([_expert_return(example, x) for x in (0, 1)]))


def agent_optimal_value(example_id: str) -> float:
    """V*_L: the optimal expected return of an agent that starts not knowing X."""
    example = get_example(example_id)
    values = optimal_values(example)
    return float(np.mean([values[0, START_NODE, dynamics.initial_knowledge(example, x)] for x in (0, 1)]))


def informed_optimal_value(example_id: str) -> float:
    """The optimal return of an agent told X at the start: what the shortest-path expert should reach."""
    values = optimal_values(get_example(example_id))
    return float(np.mean([values[0, START_NODE, x] for x in (0, 1)]))


def optimal_values(example: GraphExample) -> np.ndarray:
    """float64 (MAX_STEPS + 1, num_nodes, 3): the optimal value-to-go of (steps taken, node, knowledge).

    Terminal nodes and step MAX_STEPS are worth 0 (nothing more can be earned there).
    """
    values = np.zeros((MAX_STEPS + 1, example.num_nodes, len(KNOWLEDGE_STATES)))
    for t in reversed(range(MAX_STEPS)):
        for node in np.flatnonzero(~example.is_terminal):
            for knowledge in KNOWLEDGE_STATES:
                values[t, node, knowledge] = max(
                    _action_value(example, values[t + 1], node, knowledge, action) for action in range(NUM_ACTIONS)
                )
    return values


def _action_value(example: GraphExample, next_values: np.ndarray, node: int, knowledge: int, action: int) -> float:
    """Expected reward plus value-to-go of ``action``, over the agent's belief about X."""
    belief = {0: 0.5, 1: 0.5} if knowledge == UNKNOWN else {knowledge: 1.0}
    total = 0.0
    for x, probability in belief.items():
        moved = dynamics.step(example, node, knowledge, x, action)
        future = 0.0 if moved.terminated else next_values[moved.node, moved.knowledge]
        total += probability * (float(moved.reward) + future)
    return total


def _expert_return(example: GraphExample, x: int) -> float:
    node, knowledge, episode_return = START_NODE, UNKNOWN, 0.0
    for _ in range(MAX_STEPS):
        moved = dynamics.step(example, node, knowledge, x, example.expert_action[x, node])
        node, knowledge = int(moved.node), int(moved.knowledge)
        episode_return += float(moved.reward)
        if moved.terminated:
            break
    return episode_return


def agent_optimal_action(
    example: GraphExample, values: np.ndarray, steps_taken: int, node: int, knowledge: int
) -> int:
    """An action achieving V*_L from (steps taken, node, knowledge): the lowest index among the best.

    ``values`` is ``optimal_values(example)``.
    """
    q = [_action_value(example, values[steps_taken + 1], node, knowledge, a) for a in range(NUM_ACTIONS)]
    return int(np.argmax(q))
