"""V_E by enumeration, the map pictures and texts, and the benchmark's shape."""

import numpy as np
import pytest

from environments.minigrid.bench import bench_env_steps, format_results
from environments.minigrid.maps import GOAL_COLORS, MAPS
from environments.minigrid.render import expert_path_text, map_text, save_map_png
from environments.minigrid.values import expert_return, expert_value
from environments.minigrid.vector import MinigridVecEnv

EXPECTED_V_E = dict(zip(MAPS, (0.9265, 0.9265, 0.9389, 0.9633, 0.9500, 0.9500, 0.9500, 0.9565)))


@pytest.mark.parametrize("map_id", list(MAPS))
def test_expert_value_by_enumeration(map_id):
    assert expert_value(map_id) == pytest.approx(EXPECTED_V_E[map_id], abs=0.003)


@pytest.mark.parametrize("map_id", ["backtrack_1", "open"])
def test_expert_return_per_start_equals_the_env_following_its_expert(map_id):
    spec = MAPS[map_id]
    vec = MinigridVecEnv(map_id, list(range(64)))
    obs = vec.reset()
    starts = [(int(g), int(p)) for g, p in zip(vec.goal, vec.pose)]
    returns = np.zeros(64)
    running = np.ones(64, dtype=bool)
    while running.any():
        obs, reward, terminated, truncated, _ = vec.step(obs["expert"])
        returns += np.where(running, reward, 0.0)
        running &= ~(terminated | truncated)
    for (goal, pose), got in zip(starts, returns):
        cell, direction = divmod(pose, 4)
        start = divmod(cell, spec.height)
        assert got == pytest.approx(expert_return(map_id, GOAL_COLORS[goal], start, direction), abs=1e-6)


def test_map_text_and_expert_path():
    assert map_text("late_explore", coordinates=False).splitlines()[3] == "#......B#"
    assert expert_path_text("single_branch", "red") == "right forward forward forward forward left forward done"
    assert expert_path_text("early_explore_1", "blue", start=(1, 3)) == "forward forward done"


def test_save_map_png(tmp_path):
    path = save_map_png("open", tmp_path / "open.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bench_returns_figures_for_both_paths():
    result = bench_env_steps(ns=(4, 8), seconds=0.05, sync_max_n=4)
    first, second = result["results"]
    assert first["n"] == 4 and first["vec_steps_per_s"] > 0 and first["speedup"] > 0
    assert "sync_steps_per_s" not in second and "skipped" in second["note"]
    assert "MinigridVecEnv" in format_results(result)
