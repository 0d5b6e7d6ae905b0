"""Several Minigrid env sets stepped as one (`MinigridVecEnv.joining`): every env steps exactly as in
its own set (envs never interact, each draws only from its own generator), and `split` hands back
a state that continues exactly."""

import pickle

import numpy as np
import pytest

from environments.minigrid.vector import MinigridVecEnv
from vec_steps import same_step


def env_set(seed: int, n: int = 8) -> MinigridVecEnv:
    return MinigridVecEnv("late_explore", [np.random.SeedSequence([seed, 0, i]) for i in range(n)])


def test_joined_env_sets_step_as_each_set_alone_and_split_back_exactly():
    alone = [env_set(s, n) for s, n in ((0, 8), (1, 3), (2, 8))]
    parts = [env_set(s, n) for s, n in ((0, 8), (1, 3), (2, 8))]
    for a, p in zip(alone, parts):
        a.reset()
        p.reset()
    rows = [slice(0, 8), slice(8, 11), slice(11, 19)]
    rng = np.random.default_rng(0)
    joined = MinigridVecEnv.joining(parts)
    joined.join(parts)
    ended = 0
    for t in range(2000):  # many episodes: toggles, pickups, doors, time limits
        actions = [rng.integers(0, 7, size=a.num_envs) for a in alone]
        steps = [a.step(act) for a, act in zip(alone, actions)]
        together = joined.step(np.concatenate(actions))
        assert all(same_step(s, r, together) for s, r in zip(steps, rows)), t
        ended += int(together[2].sum() + together[3].sum())
        if t == 1000:  # hand back and join again mid-episode
            joined.split(parts)
            joined = MinigridVecEnv.joining(parts)
            joined.join(parts)
    joined.split(parts)
    assert ended > 100
    for a, p in zip(alone, parts):
        assert pickle.dumps(a.state_dict()) == pickle.dumps(p.state_dict())
        acts = rng.integers(0, 7, size=a.num_envs)
        assert same_step(a.step(acts), slice(0, a.num_envs), p.step(acts))


def test_only_sets_of_one_map_filling_the_joined_set_join():
    with pytest.raises(ValueError, match="one map"):
        MinigridVecEnv.joining([env_set(0), MinigridVecEnv("single_branch", [0])])
    joined = MinigridVecEnv.joining([env_set(0), env_set(1)])
    with pytest.raises(ValueError, match="do not fill"):
        joined.join([env_set(0)])
