"""The gymnasium graph envs: checker, seeding, the rules of docs/decisions.md "The Section 4 examples
as exact environments" on hand-written episodes."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import environments  # noqa: F401  (registers the ids)
from environments.graph.env import GraphExampleEnv
from environments.graph.examples import EXAMPLES, MAX_STEPS, UNKNOWN

GYM_IDS = [example.gym_id for example in EXAMPLES.values()]


@pytest.mark.parametrize("gym_id", GYM_IDS)
def test_gymnasium_checker_passes_without_warnings(gym_id):
    env = gym.make(gym_id).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=False)


def test_module_prefixed_id_makes_the_env():
    env = gym.make("environments:igx/GraphExample4-v0")
    assert env.unwrapped.example.id == "example_4"


def reset_to(env, x, seed_start=0):
    """Resets with successive seeds until the hidden X is ``x``; returns the first observation."""
    for seed in range(seed_start, seed_start + 100):
        obs, _ = env.reset(seed=seed)
        if env.unwrapped._x == x:
            return obs
    raise AssertionError("no seed in 100 drew the wanted X")


def run(env, actions):
    """(observations after each step, rewards, terminated flags, truncated flags, infos)."""
    trace = []
    for action in actions:
        trace.append(env.step(action))
    return trace


@pytest.mark.parametrize("x", [0, 1])
def test_example_4_detour_reveals_x_and_pays_on_the_fourth_step(x):
    env = GraphExampleEnv("example_4")
    first = reset_to(env, x)
    assert first == {"node": 0, "knowledge": UNKNOWN, "expert": 0, "step": 0}
    # A -(1)-> C reveals X, C -(0)-> A, A -(0)-> B, B -(x)-> T_x.
    trace = run(env, [1, 0, 0, x])
    observations = [step[0] for step in trace]
    assert [o["node"] for o in observations] == [2, 0, 1, 3 + x]
    assert [o["knowledge"] for o in observations] == [x, x, x, x]
    assert [o["step"] for o in observations] == [1, 2, 3, 4]
    assert [step[1] for step in trace] == pytest.approx([-0.01, -0.01, -0.01, 0.99])
    assert [step[2] for step in trace] == [False, False, False, True]
    assert not any(step[3] for step in trace)
    assert trace[-1][4]["success"]


def test_wrong_terminal_costs_the_step_and_fails():
    env = GraphExampleEnv("example_1")
    reset_to(env, 0)
    _, reward_a, *_ = env.step(0)
    obs, reward, terminated, truncated, info = env.step(1)  # B -> T1, which pays only when X = 1
    assert (obs["node"], reward_a, reward) == (3, -0.01, -0.01)
    assert (terminated, truncated, info["success"]) == (True, False, False)


def test_the_expert_label_knows_x_before_the_agent_does():
    env = GraphExampleEnv("example_2")
    assert reset_to(env, 1)["expert"] == 1  # A -> C
    assert reset_to(env, 0)["expert"] == 0  # A -> B


def test_twenty_steps_truncate():
    env = GraphExampleEnv("example_1")
    env.reset(seed=0)
    trace = run(env, [2] * MAX_STEPS)  # A has one successor: action 2 stays at A
    assert all(step[0]["node"] == 0 for step in trace)
    assert [step[3] for step in trace] == [False] * (MAX_STEPS - 1) + [True]
    assert not any(step[2] for step in trace)
    assert sum(step[1] for step in trace) == pytest.approx(-0.01 * MAX_STEPS)


def test_entering_a_terminal_on_the_last_step_is_termination_not_truncation():
    env = GraphExampleEnv("example_1")
    reset_to(env, 1)
    run(env, [2] * (MAX_STEPS - 2) + [0])
    obs, reward, terminated, truncated, info = env.step(1)
    assert obs["step"] == MAX_STEPS
    assert (reward, terminated, truncated, info["success"]) == (pytest.approx(0.99), True, False, True)


@pytest.mark.parametrize("gym_id", GYM_IDS)
def test_same_seed_same_episodes(gym_id):
    def episodes(seed):
        env = gym.make(gym_id)
        actions = np.random.Generator(np.random.PCG64(99)).integers(3, size=200)
        obs, _ = env.reset(seed=seed)
        trace = [obs]
        for action in actions:
            obs, reward, terminated, truncated, _ = env.step(int(action))
            trace.append((obs, reward, terminated, truncated))
            if terminated or truncated:
                trace.append(env.reset()[0])  # unseeded: continues the env's own generator
        return trace

    assert episodes(5) == episodes(5)
    assert episodes(5) != episodes(6)


def test_x_is_a_fair_coin_from_the_envs_own_generator():
    env = GraphExampleEnv("example_3")
    env.reset(seed=123)
    draws = []
    for _ in range(2000):
        env.reset()
        draws.append(env.unwrapped._x)
    assert 0.45 < np.mean(draws) < 0.55
    np.random.seed(0)  # the global RNG plays no part
    first = [GraphExampleEnv("example_3").reset(seed=7)[0]["expert"] for _ in range(2)]
    np.random.seed(1)
    assert first == [GraphExampleEnv("example_3").reset(seed=7)[0]["expert"] for _ in range(2)]


def test_invalid_action_is_rejected():
    env = GraphExampleEnv("example_1")
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.step(3)


def test_ansi_render_names_the_node():
    env = GraphExampleEnv("example_2", render_mode="ansi")
    env.reset(seed=0)
    env.step(0)
    assert "node B" in env.render()
