"""GraphVecEnv against the gymnasium env: the same episodes, step for step, and exact resume."""

import gymnasium as gym
import numpy as np
import pytest

import environments  # noqa: F401  (registers the ids)
from environments.graph.examples import EXAMPLES, MAX_STEPS
from environments.graph.vector import GraphVecEnv

SEEDS = [0, 1, 2, 3, 17, 2**40, 2**70]
NUM_STEPS = 300


def random_actions(num_steps, num_envs, seed=1234):
    """Mostly action 2, which stays put at most nodes, so that episodes also run into truncation."""
    generator = np.random.Generator(np.random.PCG64(seed))
    return generator.choice(3, size=(num_steps, num_envs), p=[0.1, 0.1, 0.8])


def row(obs, i):
    return {key: int(value[i]) for key, value in obs.items()}


@pytest.mark.parametrize("example_id", list(EXAMPLES))
def test_random_replay_matches_the_gymnasium_env(example_id):
    vec = GraphVecEnv(example_id, SEEDS)
    singles = [gym.make(EXAMPLES[example_id].gym_id) for _ in SEEDS]
    vec_obs = vec.reset()
    single_obs = [env.reset(seed=seed)[0] for env, seed in zip(singles, SEEDS)]
    ended_episodes = {"terminated": 0, "truncated": 0}
    for actions in random_actions(NUM_STEPS, len(SEEDS)):
        assert all(row(vec_obs, i) == single_obs[i] for i in range(len(SEEDS)))
        vec_obs, reward, terminated, truncated, info = vec.step(actions)
        for i, env in enumerate(singles):
            obs, r, term, trunc, single_info = env.step(int(actions[i]))
            assert (reward[i], terminated[i], truncated[i]) == (np.float32(r), term, trunc)
            assert info["success"][i] == single_info["success"]
            if term or trunc:
                assert row(info["final_obs"], i) == obs
                obs, _ = env.reset()
                ended_episodes["terminated" if term else "truncated"] += 1
            single_obs[i] = obs
    assert min(ended_episodes.values()) > 0  # both ways of ending were exercised


def test_arrays_have_the_contract_dtypes_and_shapes():
    vec = GraphVecEnv("example_2", [0, 1, 2])
    obs = vec.reset()
    assert tuple(obs) == vec.observation_keys == ("node", "knowledge", "expert", "step")
    assert all(value.dtype == np.int64 and value.shape == (3,) for value in obs.values())
    obs, reward, terminated, truncated, info = vec.step(np.array([0, 1, 2]))
    assert reward.dtype == np.float32 and terminated.dtype == bool and truncated.dtype == bool
    assert info["success"].dtype == bool and set(info["final_obs"]) == set(obs)
    assert (vec.num_envs, vec.num_actions, vec.max_steps) == (3, 3, MAX_STEPS)


def test_ended_episode_resets_in_the_same_step():
    vec = GraphVecEnv("example_3", [0])
    vec.reset()
    obs, reward, terminated, _, info = vec.step(np.array([0]))  # A -> B, a terminal
    assert terminated[0]
    assert info["final_obs"]["node"][0] == 1 and info["final_obs"]["step"][0] == 1
    assert obs["node"][0] == 0 and obs["step"][0] == 0 and obs["knowledge"][0] == 2


def test_state_dict_resumes_exactly():
    actions = random_actions(120, 4, seed=5)
    reference = GraphVecEnv("example_4", [10, 11, 12, 13])
    reference.reset()
    for a in actions[:50]:
        reference.step(a)
    state = reference.state_dict()
    resumed = GraphVecEnv("example_4", [0, 0, 0, 0])  # other seeds: the state must override them
    resumed.load_state_dict(state)
    for a in actions[50:]:
        expected, got = reference.step(a), resumed.step(a)
        for key in expected[0]:
            np.testing.assert_array_equal(expected[0][key], got[0][key])
            np.testing.assert_array_equal(expected[4]["final_obs"][key], got[4]["final_obs"][key])
        for e, g in zip(expected[1:4], got[1:4]):
            np.testing.assert_array_equal(e, g)


def test_state_dict_of_another_env_is_refused():
    state = GraphVecEnv("example_1", [0, 1]).state_dict()
    with pytest.raises(ValueError):
        GraphVecEnv("example_2", [0, 1]).load_state_dict(state)
    with pytest.raises(ValueError):
        GraphVecEnv("example_1", [0]).load_state_dict(state)


@pytest.mark.parametrize("actions", [np.array([3, 0]), np.array([-1, 0]), np.array([0])])
def test_bad_actions_are_rejected(actions):
    vec = GraphVecEnv("example_1", [0, 1])
    vec.reset()
    with pytest.raises(ValueError):
        vec.step(actions)


def test_seed_sequences_seed_independent_envs():
    """Training seeds are SeedSequence([run seed, 0, env index]): each env gets its own stream."""
    seeds = [np.random.SeedSequence([3, 0, i]) for i in range(64)]
    vec = GraphVecEnv("example_1", seeds)
    vec.reset()
    again = GraphVecEnv("example_1", [np.random.SeedSequence([3, 0, i]) for i in range(64)])
    again.reset()
    np.testing.assert_array_equal(vec.reset()["expert"], again.reset()["expert"])
    hidden_x = vec.state_dict()["x"]
    assert 0 < hidden_x.sum() < 64  # not one shared draw
