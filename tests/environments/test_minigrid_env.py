"""The Farama-based gymnasium env: registration, the checker, determinism and the rules of docs/reference.md
"Minigrid rules"."""

import os
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from environments.minigrid.encoding import BALL, COLOR_TO_IDX, DOOR, DOOR_OPEN, GREY
from environments.minigrid.env import ImpossiblyGoodEnv
from environments.minigrid.expert import DONE, DROP, FORWARD, LEFT, PICKUP, RIGHT, TOGGLE
from environments.minigrid.maps import GYM_IDS
from environments.minigrid.registration import register

REPO_ROOT = Path(__file__).resolve().parents[2]


def env_with(map_id, goal_color, direction=None):
    """A reset env whose episode has the wanted goal colour (and start direction), by trying seeds."""
    env = ImpossiblyGoodEnv(map_id)
    for seed in range(200):
        obs, _ = env.reset(seed=seed)
        if env.goal_color == goal_color and direction in (None, env.agent_dir):
            return env, obs
    raise AssertionError("no seed gave the wanted start")


def run(env, actions):
    for action in actions:
        result = env.step(action)
    return result


@pytest.fixture(autouse=True)
def headless_pygame(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")  # check_env also opens the "human" render mode


@pytest.mark.parametrize("gym_id", list(GYM_IDS))
def test_check_env_passes_for_every_registered_id(gym_id):
    register()
    env = gymnasium.make(gym_id)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*system font.*")  # pygame's font lookup, headless
        check_env(env.unwrapped)
    assert env.unwrapped.map.id == GYM_IDS[gym_id]
    env.close()


def test_register_is_idempotent():
    register()
    register()
    assert all(gym_id in gymnasium.registry for gym_id in GYM_IDS)


def test_make_with_module_prefix_in_a_fresh_interpreter():
    code = ("import gymnasium; env = gymnasium.make('environments:igx/LateExplore-v0'); "
            "obs, _ = env.reset(seed=0); print(sorted(obs), env.unwrapped.map.id)")
    environment = {**os.environ, "PYTHONPATH": str(REPO_ROOT)}
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=environment,
                            cwd=REPO_ROOT, timeout=60)
    assert result.returncode == 0, result.stderr
    assert "['expert', 'image', 'observed_color', 'step'] late_explore" in result.stdout


def test_same_seed_same_episode_and_render():
    def episode(seed):
        env = ImpossiblyGoodEnv("open", render_mode="rgb_array")
        obs, _ = env.reset(seed=seed)
        actions = np.random.default_rng(seed).integers(0, 5, size=60)
        trace = [(obs["image"].tobytes(), obs["expert"], env.agent_pos, env.agent_dir, env.goal_color)]
        for action in actions:
            obs, reward, terminated, truncated, _ = env.step(action)
            trace.append((obs["image"].tobytes(), obs["expert"], tuple(env.agent_pos), reward, terminated))
        frame = env.render()
        return trace, frame

    (first, frame), (again, _), (other, _) = episode(5), episode(5), episode(6)
    assert first == again
    assert first != other
    assert frame.shape == (9 * 32, 9 * 32, 3) and frame.dtype == np.uint8


def test_reset_draws_goal_start_and_direction_in_order():
    env = ImpossiblyGoodEnv("open")
    for seed in range(20):
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        goal, start, direction = rng.integers(2), rng.integers(9), rng.integers(4)
        assert env.goal_color == ("red", "blue")[goal]
        assert tuple(env.agent_pos) == env.map.start_cells[start] and env.agent_dir == direction
        assert all(env.grid.get(x, y).type == "ball" for x, y in env.map.balls)
        assert {env.grid.get(x, y).color for x, y in env.map.balls} == {env.goal_color}


def test_done_next_to_the_goal_pays_by_step_count():
    env, obs = env_with("single_branch", "red", direction=3)
    path = [RIGHT, FORWARD, FORWARD, FORWARD, FORWARD, LEFT, FORWARD]
    run(env, path)
    obs, reward, terminated, truncated, info = env.step(DONE)
    assert (terminated, truncated, info["success"]) == (True, False, True)
    assert reward == pytest.approx(1 - 0.9 * 8 / 98)
    assert obs["step"] == 8


def test_done_elsewhere_and_toggle_anywhere_end_with_zero():
    env, _ = env_with("single_branch", "red")
    assert env.step(DONE)[1:4] == (0.0, True, False)
    env, _ = env_with("single_branch", "red", direction=3)
    run(env, [RIGHT, FORWARD, FORWARD, FORWARD, FORWARD, LEFT, FORWARD])  # below the red door, facing it
    obs, reward, terminated, truncated, info = env.step(TOGGLE)
    assert (reward, terminated, truncated, info["success"]) == (0.0, True, False, False)
    assert tuple(obs["image"][1, 1]) == (DOOR, COLOR_TO_IDX["red"], DOOR_OPEN)  # toggle did open it


def test_time_limit_is_a_truncation():
    env, _ = env_with("single_branch", "red")
    for _ in range(97):
        assert env.step(LEFT)[2:4] == (False, False)
    assert env.step(LEFT)[2:4] == (False, True)
    env, _ = env_with("single_branch", "red", direction=3)
    run(env, [LEFT] * 4 + [RIGHT, FORWARD, FORWARD, FORWARD, FORWARD, LEFT, FORWARD] + [LEFT, RIGHT] * 43)
    assert env.step_count == 97
    obs, reward, terminated, truncated, info = env.step(DONE)  # done on the very last step: terminated
    assert (terminated, truncated) == (True, False) and reward == pytest.approx(0.1)


def test_observed_color_is_grey_until_a_ball_is_seen_then_the_goal_colour():
    env, obs = env_with("late_explore", "blue", direction=3)
    assert obs["observed_color"] == GREY
    obs = run(env, [FORWARD])[0]  # (1, 3) facing north: balls are far away
    assert obs["observed_color"] == GREY
    for action in [RIGHT, FORWARD, FORWARD, FORWARD, FORWARD, LEFT]:  # (5, 3) facing north: ball at (5, 1)
        obs = env.step(action)[0]
    assert BALL in obs["image"][:, :, 0]
    assert obs["observed_color"] == COLOR_TO_IDX["blue"]
    obs = run(env, [RIGHT, RIGHT])[0]  # the ball is out of sight; the colour is remembered
    assert BALL not in obs["image"][:, :, 0] and obs["observed_color"] == COLOR_TO_IDX["blue"]


def test_pickup_and_drop_change_the_grid_and_the_expert():
    env, _ = env_with("single_branch", "red", direction=0)
    run(env, [FORWARD, FORWARD, FORWARD, LEFT])  # (4, 3) facing north, the ball (4, 2) in front
    assert env.expert_action() == RIGHT  # around the ball: via (5, 3)
    obs = env.step(PICKUP)[0]
    assert env.carrying is not None and env.grid.get(4, 2) is None
    assert tuple(obs["image"][1, 2]) == (BALL, COLOR_TO_IDX["red"], 0)  # carried ball drawn at the agent
    assert obs["expert"] == FORWARD  # the freed cell (4, 2) is now the short way
    obs = env.step(DROP)[0]
    assert env.carrying is None and env.grid.get(4, 2).type == "ball" and obs["expert"] == RIGHT
    # Carry the other ball to (5, 3): both ways to the red door are blocked, so the expert says done.
    run(env, [RIGHT, RIGHT, PICKUP, LEFT])
    obs = env.step(DROP)[0]
    assert env.grid.get(5, 3).type == "ball" and obs["expert"] == DONE
