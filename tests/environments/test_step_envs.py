"""`step_envs`: a vector env steps only the envs it is given (what an evaluation waiting for a few
last episodes needs), each exactly as it would in an env set of its own, and the others stand."""

from __future__ import annotations

import numpy as np
import pytest

import environments
from vec_steps import same, same_step

# (env id, envs in the set): every family, ViZDoom with few engines (each is a real game)
FAMILIES = [("late_explore", 12), ("open", 12), ("example_4", 12), ("monster_room_1", 3)]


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
            assert same_step(expected, slice(None), whole.step_envs(stepped, actions))
            ended += int((expected[2] | expected[3]).sum())
        assert ended > 0  # episodes ended and restarted on the way: the restarts are checked too
        # the envs not given never moved: a full step now is their first step after the reset
        rest.reset()
        actions = rng.integers(0, whole.num_actions, size=n)
        assert same_step(rest.step(actions[standing]), standing, whole.step(actions))
    finally:
        for env in (whole, alone, rest):
            getattr(env, "close", lambda: None)()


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
    assert same(env.state_dict(), before)
