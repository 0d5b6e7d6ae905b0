"""``MinigridVecEnv`` equals the Farama env under ``SyncVectorEnv`` (same-step autoreset) step for step,
and continues exactly after ``state_dict``/``load_state_dict``."""

import copy

import gymnasium
import numpy as np
import pytest

from environments.minigrid.env import ImpossiblyGoodEnv
from environments.minigrid.encoding import DOOR, DOOR_OPEN
from environments.minigrid.maps import MAPS
from environments.minigrid.vector import OBSERVATION_KEYS, MinigridVecEnv

NUM_ENVS = 16
STEPS_PER_MAP = 20_000  # env steps (NUM_ENVS per vector step)


def replay_actions(rng, expert):
    """One step of actions for the NUM_ENVS envs, drawn from three kinds of behaviour:

    * envs 0-7: uniform over the five non-terminal actions, toggle and done 2% each;
    * envs 8-11: the same with toggle and done 0.5% each, so the 162-step maps reach truncation often;
    * envs 12-15: the expert's label 80% of the time (its ``done`` turned into ``toggle`` half the
      time, so doors are opened and final observations show them), else as envs 0-7.
    """
    rare = np.where(np.arange(NUM_ENVS) < 8, 0.02, 0.005)
    u = rng.random(NUM_ENVS)
    actions = np.where(u < rare, 5, np.where(u < 2 * rare, 6, rng.integers(0, 5, size=NUM_ENVS)))
    guided = (np.arange(NUM_ENVS) >= 12) & (rng.random(NUM_ENVS) < 0.8)
    expert_or_toggle = np.where((expert == 6) & (rng.random(NUM_ENVS) < 0.5), 5, expert)
    return np.where(guided, expert_or_toggle, actions).astype(np.int64)


def assert_obs_equal(vec_obs, gym_obs, rows, where):
    for key in OBSERVATION_KEYS:
        assert np.array_equal(vec_obs[key][rows], np.asarray(gym_obs[key])[rows]), (where, key, rows)


def stacked_final_obs(info, ended):
    return {key: np.stack([info["final_obs"][i][key] for i in ended]) for key in OBSERVATION_KEYS}


# Three maps in the default suite (every table is shared; these differ most: a corridor, a room
# with doors, an open room), the other five with -m slow.
DEFAULT_REPLAY_MAPS = ("single_branch", "late_explore", "open")


@pytest.mark.parametrize("map_id", [m if m in DEFAULT_REPLAY_MAPS else pytest.param(m, marks=pytest.mark.slow)
                                    for m in MAPS])
def test_replay_matches_gymnasium_sync_vector_env(map_id):
    seeds = [1000 * (list(MAPS).index(map_id) + 1) + i for i in range(NUM_ENVS)]
    sync = gymnasium.vector.SyncVectorEnv([lambda: ImpossiblyGoodEnv(map_id) for _ in seeds],
                                          autoreset_mode=gymnasium.vector.AutoresetMode.SAME_STEP)
    vec = MinigridVecEnv(map_id, seeds)
    gym_obs, _ = sync.reset(seed=seeds)
    all_rows = np.arange(NUM_ENVS)
    assert_obs_equal(vec.reset(), gym_obs, all_rows, "reset")
    counts = dict(truncated=0, success=0, grid_changes=0, doors_opened=0)
    rng = np.random.default_rng(seeds[0])
    expert = gym_obs["expert"]
    for t in range(STEPS_PER_MAP // NUM_ENVS):
        actions = replay_actions(rng, expert)
        layouts_before = vec.layout.copy()
        obs, reward, terminated, truncated, info = vec.step(actions)
        gym_obs, gym_reward, gym_terminated, gym_truncated, gym_info = sync.step(actions)
        assert np.array_equal(reward, gym_reward.astype(np.float32)), t
        assert np.array_equal(terminated, gym_terminated) and np.array_equal(truncated, gym_truncated), t
        assert_obs_equal(obs, gym_obs, all_rows, f"step {t}")
        ended = np.flatnonzero(terminated | truncated)
        if len(ended):
            assert np.array_equal(np.flatnonzero(gym_info["_final_obs"]), ended)
            assert_obs_equal({k: v[ended] for k, v in info["final_obs"].items()},
                             stacked_final_obs(gym_info, ended), slice(None), f"final {t}")
            assert np.array_equal(info["success"][ended], gym_info["final_info"]["success"][ended])
        expert = gym_obs["expert"]
        counts["truncated"] += int(truncated.sum())
        counts["success"] += int(info["success"].sum())
        final_image = info["final_obs"]["image"][ended]
        counts["doors_opened"] += int(((final_image[..., 0] == DOOR) & (final_image[..., 2] == DOOR_OPEN)).any(axis=(1, 2)).sum())
        counts["grid_changes"] += int(((vec.layout != layouts_before) & ~(terminated | truncated)).sum())
    sync.close()
    assert all(count > 0 for count in counts.values()), counts  # every kind of event was exercised


def test_state_dict_round_trip_continues_identically():
    map_id = "single_branch"
    vec = MinigridVecEnv(map_id, list(range(8)))
    vec.reset()
    rng = np.random.default_rng(0)
    actions = np.where(rng.random((2000, 8)) < 0.02, 6, rng.integers(0, 5, size=(2000, 8)))
    cut = 0
    while not (vec.carrying.any() and (vec.step_count > 0).all()):  # cut mid-episode, a grid changed
        vec.step(actions[cut])
        cut += 1
    state = copy.deepcopy(vec.state_dict())
    assert_plain(state)
    restored = MinigridVecEnv(map_id, list(range(100, 108)))  # other seeds: the state overrides them
    restored.load_state_dict(state)
    for a in actions[cut:cut + 300]:
        expected, got = vec.step(a), restored.step(a)
        for key in OBSERVATION_KEYS:
            assert np.array_equal(expected[0][key], got[0][key])
            assert np.array_equal(expected[4]["final_obs"][key], got[4]["final_obs"][key])
        for e, g in zip(expected[1:4], got[1:4]):
            assert np.array_equal(e, g)


def assert_plain(value):
    if isinstance(value, dict):
        for key, item in value.items():
            assert isinstance(key, str)
            assert_plain(item)
    elif isinstance(value, list):
        for item in value:
            assert_plain(item)
    else:
        assert isinstance(value, (np.ndarray, int, float, bool, str)), type(value)


def test_load_state_dict_rejects_another_map_or_size():
    state = MinigridVecEnv("open", [0, 1]).state_dict()
    with pytest.raises(ValueError):
        MinigridVecEnv("late_explore", [0, 1]).load_state_dict(state)
    with pytest.raises(ValueError):
        MinigridVecEnv("open", [0, 1, 2]).load_state_dict(state)


def test_protocol_shapes_dtypes_and_seeding():
    vec = MinigridVecEnv("igx/LateExplore-v0", [np.random.SeedSequence([3, 0, i]) for i in range(5)])
    assert (vec.num_envs, vec.num_actions, vec.max_steps, vec.map_id) == (5, 7, 162, "late_explore")
    obs = vec.reset()
    expected = {"image": (np.uint8, (5, 3, 3, 3)), "observed_color": (np.int64, (5,)),
                "expert": (np.int64, (5,)), "step": (np.int64, (5,))}
    assert {k: (v.dtype.type, v.shape) for k, v in obs.items()} == expected
    obs, reward, terminated, truncated, info = vec.step(np.zeros(5, dtype=np.int64))
    assert reward.dtype == np.float32 and terminated.dtype == bool and truncated.dtype == bool
    assert info["success"].dtype == bool and set(info["final_obs"]) == set(OBSERVATION_KEYS)
    with pytest.raises(ValueError):
        vec.step(np.full(5, 7))
    # make_vec(id, [s]) and gymnasium's reset(seed=s) start the same episode.
    env = ImpossiblyGoodEnv("late_explore")
    env.reset(seed=11)
    one = MinigridVecEnv("late_explore", [11])
    one.reset()
    assert env.goal_color == ("red", "blue")[one.goal[0]]
    assert one.pose[0] == (env.agent_pos[0] * 9 + env.agent_pos[1]) * 4 + env.agent_dir
