"""``VizdoomVecEnv`` equals the gymnasium env under ``SyncVectorEnv`` (same-step autoreset) step by
step, and ``state_dict``/``load_state_dict`` continue exactly (replay) or restart (documented)."""

import copy

import gymnasium
import numpy as np
import pytest

from environments.vizdoom import make_vec
from environments.vizdoom.env import MonsterRoomEnv
from environments.vizdoom.game import TURN_LEFT
from environments.vizdoom.policies import RoutePolicy
from environments.vizdoom.vector import OBSERVATION_KEYS, VizdoomVecEnv

NUM_ENVS = 4
REPLAY_STEPS = 150  # vector steps: 600 env steps per path and map
MAX_TURNS = 72  # turning in place until the time limit starts a new episode


class MixedPolicy:
    """Env 0 uniform random; env 1 the expert's label 80% of the time, else random; env 2 always the
    east route (dies when the monster is east); env 3 always turns left (reaches the time limit)."""

    def __init__(self, env_id, seed):
        self.rng = np.random.default_rng(seed)
        self.route = RoutePolicy(env_id)

    def __call__(self, obs, readings, ended):
        random = self.rng.integers(0, 4, size=NUM_ENVS)
        guided = np.where(self.rng.random() < 0.8, obs["expert"][1], random[1])
        if ended[2]:
            self.route.reset()
        return np.array([random[0], guided, self.route.act(readings[2]), TURN_LEFT], dtype=np.int64)


def _assert_obs_equal(vec_obs, gym_obs, where):
    for key in OBSERVATION_KEYS:
        assert np.array_equal(vec_obs[key], np.asarray(gym_obs[key])), (where, key)


# monster_room_2 with -m slow: both rooms are one layout table apart, and each takes tens of seconds
@pytest.mark.parametrize("env_id", ["monster_room_1", pytest.param("monster_room_2", marks=pytest.mark.slow)])
def test_replay_matches_gymnasium_sync_vector_env(env_id):
    seeds = [11 * (k + 1) for k in range(NUM_ENVS)]
    sync = gymnasium.vector.SyncVectorEnv([lambda: MonsterRoomEnv(env_id) for _ in seeds],
                                          autoreset_mode=gymnasium.vector.AutoresetMode.SAME_STEP)
    vec = VizdoomVecEnv(env_id, seeds)
    gym_obs, _ = sync.reset(seed=seeds)
    obs = vec.reset()
    _assert_obs_equal(obs, gym_obs, "reset")
    policy, endings = MixedPolicy(env_id, 0), set()
    ended = np.ones(NUM_ENVS, dtype=bool)
    for t in range(REPLAY_STEPS):
        actions = policy(obs, [episode.last_reading for episode in vec.episodes], ended)
        obs, reward, terminated, truncated, info = vec.step(actions)
        gym_obs, gym_reward, gym_terminated, gym_truncated, gym_info = sync.step(actions)
        assert np.array_equal(reward, gym_reward.astype(np.float32)), t
        assert np.array_equal(terminated, gym_terminated) and np.array_equal(truncated, gym_truncated), t
        _assert_obs_equal(obs, gym_obs, f"step {t}")
        ended = terminated | truncated
        rows = np.flatnonzero(ended)
        if len(rows):
            assert np.array_equal(np.flatnonzero(gym_info["_final_obs"]), rows)
            for key in OBSERVATION_KEYS:
                expected = np.stack([np.asarray(gym_info["final_obs"][i][key]) for i in rows])
                assert np.array_equal(info["final_obs"][key][rows], expected), (t, key)
            assert np.array_equal(info["success"][rows], gym_info["final_info"]["success"][rows])
            endings.update(gym_info["final_info"]["ending"][rows])
    sync.close(), vec.close()
    assert {"death", "exit", "timeout"} <= endings and endings & {"no-progress", "use-use", "left-right-left",
                                                                   "right-left-right"}, endings


def _assert_plain(value):
    if isinstance(value, dict):
        assert all(isinstance(key, str) for key in value)
        for item in value.values():
            _assert_plain(item)
    elif isinstance(value, list):
        for item in value:
            _assert_plain(item)
    else:
        assert value is None or isinstance(value, (np.ndarray, int, float, bool, str)), type(value)


def _assert_same_step(e, g):
    for key in OBSERVATION_KEYS:
        assert np.array_equal(e[0][key], g[0][key]) and np.array_equal(e[4]["final_obs"][key], g[4]["final_obs"][key])
    for a, b in zip(e[1:4], g[1:4]):
        assert np.array_equal(a, b)
    assert np.array_equal(e[4]["success"], g[4]["success"])


def _route_step(vec, policies, ended):
    """One step of the east route in every env (each env's policy restarts with its episode)."""
    for policy, reset in zip(policies, ended):
        if reset:
            policy.reset()
    actions = np.array([p.act(e.last_reading) for p, e in zip(policies, vec.episodes)], dtype=np.int64)
    result = vec.step(actions)
    return actions, result, result[2] | result[3]


def test_state_dict_replay_continues_exactly_mid_episode():
    env_id, seeds = "monster_room_1", [3, 4, 5, 6]
    vec = VizdoomVecEnv(env_id, seeds)
    vec.reset()
    assert {start.side for start in vec.episode_starts()} == {0, 1}  # both monster sides are in play
    policies = [RoutePolicy(env_id) for _ in seeds]
    ended = np.ones(len(seeds), dtype=bool)
    for _ in range(7):  # to just past the USE on the east door: an east monster is waking up
        _, _, ended = _route_step(vec, policies, ended)
    assert (vec.current_obs()["step"] == 7).all() and not ended.any()  # the cut is mid-episode everywhere
    state, cut_obs = copy.deepcopy(vec.state_dict()), vec.current_obs()
    _assert_plain(state)
    recorded, expected = [], []
    for _ in range(40):
        actions, result, ended = _route_step(vec, policies, ended)
        recorded.append(actions)
        expected.append(result)
    restored = VizdoomVecEnv(env_id, [90, 91, 92, 93])  # other seeds: the state overrides them
    restored.load_state_dict(state)
    _assert_obs_equal(restored.current_obs(), cut_obs, "cut")
    for actions, e in zip(recorded, expected):
        _assert_same_step(e, restored.step(actions))
    assert any(e[4]["success"].any() for e in expected) and any((e[1] == -2).any() for e in expected)
    vec.close(), restored.close()


def test_state_dict_without_replay_restarts_episodes_and_keeps_later_starts():
    vec = VizdoomVecEnv("monster_room_2", [8, 9])
    vec.reset()
    for _ in range(5):
        vec.step(np.array([TURN_LEFT, TURN_LEFT]))
    state = copy.deepcopy(vec.state_dict())
    starts = vec.episode_starts()
    restarted = VizdoomVecEnv("monster_room_2", [8, 9])
    restarted.load_state_dict(state, replay=False)
    assert restarted.episode_starts() == starts and (restarted.current_obs()["step"] == 0).all()
    # Every later episode start is the uninterrupted run's: same sides and engine seeds.
    later = []
    for env in (vec, restarted):
        for _ in range(MAX_TURNS):
            env.step(np.array([TURN_LEFT, TURN_LEFT]))
        later.append(env.episode_starts())
    assert later[0] == later[1] and later[0] != starts
    vec.close(), restarted.close()


def test_load_state_dict_rejects_another_room_or_size_and_protocol_shapes():
    vec = make_vec("igx/MonsterRoom1-v0", [np.random.SeedSequence([3, 0, i]) for i in range(2)])
    assert (vec.num_envs, vec.num_actions, vec.max_steps, vec.env_id) == (2, 4, 72, "monster_room_1")
    obs = vec.reset()
    expected = {"image": (np.uint8, (2, 1, 84, 84)), "expert": (np.int64, (2,)), "step": (np.int64, (2,))}
    assert {k: (v.dtype.type, v.shape) for k, v in obs.items()} == expected
    obs, reward, terminated, truncated, info = vec.step(np.zeros(2, dtype=np.int64))
    assert reward.dtype == np.float32 and terminated.dtype == bool and truncated.dtype == bool
    assert info["success"].dtype == bool and set(info["final_obs"]) == set(OBSERVATION_KEYS)
    with pytest.raises(ValueError):
        vec.step(np.full(2, 4))
    state = vec.state_dict()
    with pytest.raises(ValueError):
        VizdoomVecEnv("monster_room_2", [0, 1]).load_state_dict(state)
    with pytest.raises(ValueError):
        VizdoomVecEnv("monster_room_1", [0]).load_state_dict(state)
    # make_vec(id, [s]) and gymnasium's reset(seed=s) start the same episode.
    env = MonsterRoomEnv("monster_room_1")
    gym_obs, info = env.reset(seed=11)
    one = VizdoomVecEnv("monster_room_1", [11])
    _assert_obs_equal(one.reset(), {k: np.asarray(v)[None] for k, v in gym_obs.items()}, "seed 11")
    assert one.episode_starts()[0].side == info["side"] and one.episode_starts()[0].engine_seed == info["engine_seed"]
    env.close(), one.close(), vec.close()
