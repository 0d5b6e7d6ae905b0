"""Exact values of the graph examples: the table of docs/decisions.md "The Section 4 examples as exact
environments", the expert's rollouts, the DP's policy."""

import numpy as np
import pytest

from environments.exact import graph as exact_graph
from environments.graph.env import GraphExampleEnv
from environments.graph.examples import EXAMPLES, UNKNOWN, get_example

# (V_E, V*_L) of that table.
TABLE = {
    "example_1": (0.98, 0.98),
    "example_2": (0.98, 0.97),
    "example_3": (0.99, 0.97),
    "example_4": (0.98, 0.96),
}


@pytest.mark.parametrize("example_id", list(EXAMPLES))
def test_values_of_the_decisions_table(example_id):
    v_expert, v_agent = TABLE[example_id]
    assert exact_graph.expert_value(example_id) == pytest.approx(v_expert, abs=1e-12)
    assert exact_graph.agent_optimal_value(example_id) == pytest.approx(v_agent, abs=1e-12)


@pytest.mark.parametrize("example_id", list(EXAMPLES))
def test_the_expert_is_optimal_for_an_agent_told_x(example_id):
    informed = exact_graph.informed_optimal_value(example_id)
    assert informed == pytest.approx(exact_graph.expert_value(example_id), abs=1e-12)


def follow(env, seed, choose):
    """Return of one episode of ``env`` from ``reset(seed)``, acting by ``choose(obs)``."""
    obs, _ = env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(choose(obs))
        total += reward
        done = terminated or truncated
    return total


@pytest.mark.parametrize("example_id", list(EXAMPLES))
def test_expert_value_agrees_with_monte_carlo_rollouts_of_the_envs_expert(example_id):
    env = GraphExampleEnv(example_id)
    returns = np.array([follow(env, seed, lambda obs: obs["expert"]) for seed in range(300)])
    tolerance = 3 * returns.std() / np.sqrt(len(returns)) + 1e-9
    assert abs(returns.mean() - exact_graph.expert_value(example_id)) <= tolerance


@pytest.mark.parametrize("example_id", list(EXAMPLES))
def test_the_dp_policy_earns_v_star_in_the_env(example_id):
    """Following the DP's own policy in the gymnasium env earns V*_L, for either X."""
    example = get_example(example_id)
    values = exact_graph.optimal_values(example)

    def choose(obs):
        return exact_graph.agent_optimal_action(example, values, obs["step"], obs["node"], obs["knowledge"])

    env = GraphExampleEnv(example_id)
    by_x = {}
    for seed in range(40):
        episode_return = follow(env, seed, choose)
        by_x.setdefault(env._x, set()).add(round(episode_return, 12))
    assert set(by_x) == {0, 1} and all(len(returns) == 1 for returns in by_x.values())
    mean = np.mean([returns.pop() for returns in by_x.values()])
    assert mean == pytest.approx(exact_graph.agent_optimal_value(example_id), abs=1e-12)


def agent_optimal_path(example_id, x):
    """Node names the DP's policy visits when the hidden X is ``x``."""
    example = get_example(example_id)
    values = exact_graph.optimal_values(example)
    node, knowledge, path = 0, UNKNOWN, ["A"]
    for t in range(20):
        action = exact_graph.agent_optimal_action(example, values, t, node, knowledge)
        node = int(example.next_node[node, action])
        knowledge = x if example.reveals[node] else knowledge
        path.append(example.node_names[node])
        if example.is_terminal[node]:
            break
    return path


@pytest.mark.parametrize(
    "example_id, x, path",
    [
        ("example_1", 1, ["A", "B", "T1"]),
        ("example_2", 0, ["A", "B", "T0"]),
        ("example_2", 1, ["A", "B", "A", "C", "T1"]),  # a blind guess, then backtrack
        ("example_3", 1, ["A", "D", "A", "C"]),
        ("example_4", 0, ["A", "C", "A", "B", "T0"]),  # the detour ADVISOR misses
    ],
)
def test_agent_optimal_paths_are_those_of_the_paper(example_id, x, path):
    assert agent_optimal_path(example_id, x) == path
