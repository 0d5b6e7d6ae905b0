"""`step_envs`: a vector env steps only the envs it is given (what an evaluation waiting for a few
last episodes needs), each exactly as it would in an env set of its own, and the others stand."""

from __future__ import annotations

import numpy as np
import pytest

import environments

# (env id, envs in the set): every family, ViZDoom with few engines (each is a real game)
FAMILIES = [("late_explore", 12), ("open", 12), ("example_4", 12), ("monster_room_1", 3)]


def assert_same_step(got, expected) -> None:
    (obs, reward, terminated, truncated, info), (obs2, reward2, terminated2, truncated2, info2) = got, expected
    for key in obs2:
        np.testing.assert_array_equal(obs[key], obs2[key], err_msg=key)
        np.testing.assert_array_equal(info["final_obs"][key], info2["final_obs"][key], err_msg=key)
    for mine, theirs in ((reward, reward2), (terminated, terminated2), (truncated, truncated2),
                         (info["success"], info2["success"])):
        np.testing.assert_array_equal(mine, theirs)


@pytest.mark.parametrize("env_id, n", FAMILIES)
def test_the_given_envs_step_as_a_set_of_their_own_and_the_others_stand(env_id, n):
    stepped = np.array(sorted({0, 2, n - 1}))
    standing = np.setdiff1d(np.arange(n), stepped)
    whole = environments.make_vec(env_id, list(range(n)))
    alone = environments.make_vec(env_id, stepped.tolist())  # env i seeded i, as in `whole`
    rest = environments.make_vec(env_id, standing.tolist())
    try:
        whole.reset(), alone.reset()
        rng, ended = np.random.default_rng(0), 0
        for _ in range(40):
            actions = rng.integers(0, whole.num_actions, size=len(stepped))
            expected = alone.step(actions)
            assert_same_step(whole.step_envs(stepped, actions), expected)
            ended += int((expected[2] | expected[3]).sum())
        assert ended > 0  # episodes ended and restarted on the way: the restarts are checked too
        # the envs not given never moved: a full step now is their first step after the reset
        rest.reset()
        actions = rng.integers(0, whole.num_actions, size=n)
        assert_same_step(select(whole.step(actions), standing), rest.step(actions[standing]))
    finally:
        for env in (whole, alone, rest):
            getattr(env, "close", lambda: None)()


def select(step, rows: np.ndarray):
    """A step's five values cut to `rows`."""
    obs, reward, terminated, truncated, info = step
    cut = lambda d: {k: v[rows] for k, v in d.items()}  # noqa: E731
    return (cut(obs), reward[rows], terminated[rows], truncated[rows],
            {"final_obs": cut(info["final_obs"]), "success": info["success"][rows]})


@pytest.mark.parametrize("envs, actions, message", [
    ([2, 1], [0, 0], "increasing"),
    ([0, 12], [0, 0], "0..11"),
    ([0.0, 1.0], [0, 0], "increasing integer array"),
    ([[0, 1]], [0, 0], "increasing integer array"),
    ([0, 1], [0], "shape (2,)"),
    ([0, 1], [0, 7], "0..6"),
])
def test_bad_envs_or_actions_are_refused_and_nothing_moves(envs, actions, message):
    env = environments.make_vec("late_explore", list(range(12)))
    env.reset()
    before = env.state_dict()
    with pytest.raises(ValueError) as refused:
        env.step_envs(np.array(envs), np.array(actions))
    assert message in str(refused.value)
    after = env.state_dict()
    for key, value in before.items():
        assert np.array_equal(np.asarray(value, dtype=object), np.asarray(after[key], dtype=object)), key
