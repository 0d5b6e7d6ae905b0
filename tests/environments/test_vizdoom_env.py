"""The gymnasium Monster Room env: registration without importing vizdoom, gymnasium's checker,
seeding, the rules in the engine (time limit, early stops), the window, and the pictures."""

import math
import os
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import environments

from environments.vizdoom import GYM_IDS, VIZDOOM_ENVS
from environments.vizdoom.env import MonsterRoomEnv
from environments.vizdoom.game import FORWARD, IDLE, TURN_LEFT, TURN_RIGHT, USE, DoomRoom
from environments.vizdoom.layouts import LAYOUTS
from environments.vizdoom.registration import register
from environments.vizdoom.rules import MAX_STEPS
from environments.vizdoom.wad import wad_path


def test_catalog_rows_and_lazy_import():
    assert [(i.id, i.gym_id, i.max_steps, i.num_actions, i.family) for i in VIZDOOM_ENVS] == [
        ("monster_room_1", "igx/MonsterRoom1-v0", 72, 4, "vizdoom"),
        ("monster_room_2", "igx/MonsterRoom2-v0", 72, 4, "vizdoom")]
    assert VIZDOOM_ENVS[0].aliases == ("ImpossiblyGoodVizDoomMonsterRoom1-v0", "ImpossiblyGoodVizDoomMonsterRoom-v0")
    assert VIZDOOM_ENVS[1].aliases == ("ImpossiblyGoodVizDoomMonsterRoom2-v0", "ImpossiblyGoodVizDoomMonsterHall-v0")
    assert all(i.v_expert is None and i.v_agent_optimal is None for i in VIZDOOM_ENVS)
    code = ("import sys, environments.vizdoom, environments.vizdoom.registration as r, environments.vizdoom.episode;"
            "r.register(); import environments.vizdoom.udmf, environments.vizdoom.wad;"
            "assert 'vizdoom' not in sys.modules and 'torch' not in sys.modules, 'imported'")
    root = str(Path(environments.__file__).resolve().parent.parent)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [root, os.environ.get("PYTHONPATH")]))}
    subprocess.run([sys.executable, "-c", code], check=True, env=env)


def test_registered_ids_and_aliases_make_the_right_room():
    register()
    for gym_id, env_id in GYM_IDS.items():
        assert gymnasium.spec(gym_id).kwargs == {"env_id": env_id}
    env = gymnasium.make("ImpossiblyGoodVizDoomMonsterHall-v0")
    assert env.unwrapped.env_id == "monster_room_2"
    env.close()


def test_gymnasium_checker_passes():
    register()
    env = gymnasium.make("igx/MonsterRoom1-v0", render_mode="rgb_array").unwrapped
    check_env(env, skip_render_check=False)
    obs, _ = env.reset(seed=0)
    assert obs["image"].dtype == np.uint8 and obs["image"].shape == (1, 84, 84) and obs["step"] == 0
    assert 30 < obs["image"].mean() < 220 and obs["image"].std() > 10  # a real frame, not a blank
    assert env.render().shape == (240, 320, 3)
    env.close()


def _rollout(env, seed, actions):
    obs, info = env.reset(seed=seed)
    trace = [(info["side"], info["engine_seed"], obs["image"].tobytes(), obs["expert"])]
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        trace.append((obs["image"].tobytes(), obs["expert"], obs["step"], reward, terminated, truncated))
        if terminated or truncated:
            obs, info = env.reset()
            trace.append((info["side"], info["engine_seed"], obs["image"].tobytes()))
    return trace


def test_seeding_is_reproducible_and_seeds_differ():
    actions = np.random.default_rng(1).choice(4, size=150, p=[0.4, 0.25, 0.25, 0.1])
    one, two = MonsterRoomEnv("monster_room_2"), MonsterRoomEnv("monster_room_2")
    first = _rollout(one, 5, actions)
    assert first == _rollout(two, 5, actions)
    assert len({trace[0] for trace in first if len(trace) == 3}) == 2  # episodes on both sides (maps)
    sides = [one.reset(seed=s)[1]["side"] for s in range(20)]
    assert 0 < sum(sides) < 20  # both sides come up
    assert _rollout(one, 5, actions) == first  # whatever map the engine had loaded before
    assert _rollout(one, 6, actions) != first
    one.close(), two.close()


def test_time_limit_truncates_with_zero_reward_and_early_stops():
    env = MonsterRoomEnv("monster_room_1")
    env.reset(seed=0)
    rewards = []
    for t in range(MAX_STEPS):  # spinning in place breaks no rule
        obs, reward, terminated, truncated, info = env.step(TURN_LEFT)
        rewards.append(reward)
        assert obs["step"] == t + 1 and not terminated and truncated == (t == MAX_STEPS - 1)
    assert info["ending"] == "timeout" and rewards[-1] == 0.0
    assert rewards[:-1] == pytest.approx([-0.001] * (MAX_STEPS - 1))  # no movement, no bonus
    assert obs["image"].std() > 10  # the truncated step's observation is a real frame
    for actions, ending in [([TURN_LEFT, TURN_RIGHT, TURN_LEFT], "left-right-left"), ([USE, USE], "use-use"),
                            ([TURN_RIGHT, TURN_LEFT, TURN_RIGHT], "right-left-right")]:
        env.reset(seed=1)
        results = [env.step(a) for a in actions]
        assert [r[2] for r in results] == [False] * (len(actions) - 1) + [True]
        assert results[-1][4]["ending"] == ending and results[-1][1] == -0.05
    env.close()
    hall = MonsterRoomEnv("monster_room_2")  # starts facing east: walk into the far east wall
    hall.reset(seed=0)
    for _ in range(20):
        obs, reward, terminated, _, info = hall.step(FORWARD)
        if terminated:
            break
    assert info["ending"] == "no-progress" and reward == -0.05 and obs["step"] > 3
    hall.close()


# -- windows --------------------------------------------------------------------------------------------

def _steer(reading, target, threshold):
    dx, dy = target[0] - reading.x, target[1] - reading.y
    norm = math.hypot(dx, dy)
    fx, fy = math.cos(math.radians(reading.angle)), math.sin(math.radians(reading.angle))
    if (dx * fx + dy * fy) / norm > threshold:
        return FORWARD
    return TURN_LEFT if fx * dy - fy * dx > 0 else TURN_RIGHT


def _watch_through_window(env_id, side, path, window_blocks):
    """Walk ``path`` to the window, turn to face the monster, then stand still until step 72.

    Engine level (the env's early-stop rules would end an episode of standing still). Returns
    (health readings, steps spent facing the monster)."""
    room = DoomRoom(wad_path(env_id, window_blocks=window_blocks))
    monster = LAYOUTS[env_id].monsters[side].position
    reading = room.start(side, 3)
    waypoint, facing, healths = 0, 0, []
    for _ in range(MAX_STEPS):
        if waypoint < len(path) and math.dist(reading.position, path[waypoint]) < 24:
            waypoint += 1
        if waypoint < len(path):
            action = _steer(reading, path[waypoint], 0.95)
        elif facing or _steer(reading, monster, 0.96) == FORWARD:
            action, facing = IDLE, facing + 1
        else:
            action = _steer(reading, monster, 0.96)
        reading = room.act(action)
        healths.append(reading.health)
        if reading.finished:
            break
    room.close()
    return healths, facing


WINDOW_WATCHES = [("monster_room_1", 1, [(0, 0), (144, 0)]), ("monster_room_1", 0, [(0, 0), (-144, 0)]),
                  ("monster_room_2", 1, [(0, -48), (128, 0)])]


@pytest.mark.parametrize("env_id, side, path", WINDOW_WATCHES)
def test_the_monster_cannot_kill_through_a_window(env_id, side, path):
    healths, facing = _watch_through_window(env_id, side, path, window_blocks=True)
    assert len(healths) == MAX_STEPS and set(healths) == {100.0} and facing > 40
    # The same watch with the window lines' blocking flags removed gets the player killed.
    healths, _ = _watch_through_window(env_id, side, path, window_blocks=False)
    assert healths[-1] <= 0 and len(healths) < MAX_STEPS


# -- pictures -------------------------------------------------------------------------------------------

def test_map_and_first_person_pictures(tmp_path):
    from PIL import Image

    from environments.vizdoom.render import save_first_person_png, save_map_png

    for env_id in LAYOUTS:
        picture = np.asarray(Image.open(save_map_png(env_id, tmp_path / f"{env_id}.png")).convert("RGB"))
        assert picture.shape[1] == 1400 and picture.std() > 20
    frame = np.asarray(Image.open(save_first_person_png("monster_room_1", tmp_path / "fp.png")).convert("L"))
    assert frame.shape == (336, 336 + 8 + 320)
    assert frame[:, :336].std() > 10 and frame[:240, 344:].std() > 10
