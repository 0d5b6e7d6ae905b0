"""The Minigrid DP: V*_L against V_E, the pickup/drop bound, and the DP's policy run in the real env."""

import numpy as np
import pytest

from environments.base import make_generator
from environments.exact import minigrid as exact_minigrid
from environments.minigrid.encoding import BALL, GREY, encode_map, goal_color_id, passable_of_encoding
from environments.minigrid.env import ImpossiblyGoodEnv
from environments.minigrid.episode import draw_episode
from environments.minigrid.expert import DIR_TO_VEC, UNREACHABLE, distances_to_goal
from environments.minigrid.maps import GOAL_COLORS, MAPS

MAP_IDS = list(MAPS)


@pytest.mark.parametrize("map_id", MAP_IDS)
def test_agent_optimal_never_beats_the_expert(map_id):
    assert exact_minigrid.agent_optimal_value(map_id) <= exact_minigrid.expert_value(map_id) + 1e-12


def test_single_branch_agent_optimal_equals_the_expert():
    """The corridor to both doors passes the balls: the agent sees the colour before it must choose."""
    assert exact_minigrid.agent_optimal_value("single_branch") == pytest.approx(
        exact_minigrid.expert_value("single_branch"), abs=1e-12
    )


@pytest.mark.parametrize("map_id", [m for m in MAP_IDS if m != "single_branch"])
def test_every_other_map_has_a_gap(map_id):
    assert exact_minigrid.expert_value(map_id) - exact_minigrid.agent_optimal_value(map_id) > 0.02


@pytest.mark.parametrize("map_id", MAP_IDS)
def test_the_bfs_expert_is_optimal_for_an_agent_told_the_colour(map_id):
    informed = exact_minigrid.informed_optimal_value(map_id)
    assert informed == pytest.approx(exact_minigrid.expert_value(map_id), abs=1e-12)


@pytest.mark.parametrize("map_id", MAP_IDS)
def test_pickup_and_drop_cannot_raise_the_value(map_id):
    bound = exact_minigrid.pickup_bound_value(map_id)
    assert bound == pytest.approx(exact_minigrid.agent_optimal_value(map_id), abs=1e-12)


@pytest.mark.parametrize("map_id, most_moves_saved", [("single_branch", 1), ("open", 2), ("late_explore", 0)])
def test_removing_balls_shortens_some_paths(map_id, most_moves_saved):
    """Why the pickup bound is needed: a ball can stand on a shortcut (the module docstring's claim)."""
    spec = MAPS[map_id]
    grid = encode_map(spec, 0)
    with_balls = passable_of_encoding(grid)
    without_balls = with_balls | (grid[..., 0] == BALL)
    saved = 0
    for color in GOAL_COLORS:
        before = distances_to_goal(with_balls, spec.door(color)).astype(np.int64)[with_balls]
        after = distances_to_goal(without_balls, spec.door(color)).astype(np.int64)[with_balls]
        reachable = before != UNREACHABLE
        saved = max(saved, int((before - after)[reachable].max()))
    assert saved == most_moves_saved


@pytest.mark.parametrize("map_id", MAP_IDS)
def test_a_ball_in_front_is_always_seen(map_id):
    """So a pickup never happens before the colour is known (the module docstring's argument)."""
    spec = MAPS[map_id]
    sees = exact_minigrid.ball_sighting_poses(spec)
    passable = passable_of_encoding(encode_map(spec, 0))
    facing_a_ball = 0
    for x, y, d in zip(*np.nonzero(passable[..., None] & np.ones(4, dtype=bool))):
        dx, dy = DIR_TO_VEC[d]
        if (x + dx, y + dy) in spec.balls:
            facing_a_ball += 1
            assert sees[x, y, d]
    assert facing_a_ball > 0


def seed_for(spec, goal_index, start, direction):
    """A reset seed whose episode starts from the given state (the env's own draws, replayed)."""
    for seed in range(100_000):
        drawn = draw_episode(make_generator(seed), spec)
        if (drawn.goal_index, drawn.start, drawn.direction) == (goal_index, start, direction):
            return seed
    raise AssertionError("no seed found")


def knowledge_of(observed_color):
    if observed_color == GREY:
        return exact_minigrid.UNKNOWN
    return [goal_color_id(g) for g in (0, 1)].index(observed_color)


def run_dp_policy(env, solution, seed):
    """Return of one episode of the DP's policy in the gymnasium env, reading pose and colour from the env."""
    shape = (env.width, env.height, 4)
    obs, _ = env.reset(seed=seed)
    episode_return, done = 0.0, False
    while not done:
        pose = int(np.ravel_multi_index((*env.agent_pos, env.agent_dir), shape))
        action = solution.best_action(obs["step"], knowledge_of(obs["observed_color"]), pose)
        obs, reward, terminated, truncated, _ = env.step(action)
        episode_return += reward
        done = terminated or truncated
    return episode_return


@pytest.mark.parametrize("map_id", MAP_IDS)
def test_the_dp_policy_earns_its_value_in_the_env_from_every_start(map_id):
    """The DP's model (moves, sightings, rewards) is the env's: its policy earns exactly what it predicts.

    From a start pose that sees no ball the DP predicts the mean over both colours, so the returns of
    the two colours are averaged per start pose; a pose that sees a ball predicts each colour's return.
    """
    spec = MAPS[map_id]
    solution = exact_minigrid.solve(map_id)
    env = ImpossiblyGoodEnv(map_id)
    for start in spec.start_cells:
        for direction in range(4):
            pose = int(np.ravel_multi_index((*start, direction), (spec.width, spec.height, 4)))
            returns = [run_dp_policy(env, solution, seed_for(spec, g, start, direction)) for g in (0, 1)]
            predicted = [solution.start_value(pose, g) for g in (0, 1)]
            if solution.model.sees_ball[pose]:
                assert returns == pytest.approx(predicted, abs=1e-9)
            else:
                assert np.mean(returns) == pytest.approx(predicted[0], abs=1e-9)
            assert min(returns) > 0  # the DP's policy always finishes at the right door
