"""The vectorised Minigrid env draws episode starts ahead (`episode.draw_episodes`, DRAWS_AHEAD at a
time) and must start exactly the episodes that `episode.draw_episode`, the gymnasium env's draw,
gives from the same generator: the same numbers, the generator left in the same state, through
refills, checkpoints (with the unused draws kept) and states saved before draws were kept ahead."""

import numpy as np
import pytest

from environments.base import make_generator
from environments.minigrid.encoding import NUM_ACTIONS
from environments.minigrid.episode import draw_episode, draw_episodes
from environments.minigrid.expert import DONE
from environments.minigrid.maps import MAPS
from environments.minigrid.vector import DRAWS_AHEAD, MinigridVecEnv

MAP_IDS = sorted(MAPS)


def pose_of(spec, start) -> int:
    return (start.start[0] * spec.height + start.start[1]) * 4 + start.direction


@pytest.mark.parametrize("map_id", MAP_IDS)
def test_drawn_ahead_rows_are_the_draws_of_successive_episodes(map_id):
    spec = MAPS[map_id]
    for seed in range(60):
        one_by_one, ahead = make_generator(seed), make_generator(seed)
        one_by_one.random(seed % 3)  # generators met mid-stream too
        ahead.random(seed % 3)
        for count in (1, 5, DRAWS_AHEAD):
            expected = [draw_episode(one_by_one, spec) for _ in range(count)]
            rows = draw_episodes(ahead, spec, count)
            assert rows.shape == (count, 3)
            assert [(e.goal_index, e.start, e.direction) for e in expected] == \
                [(int(g), spec.start_cells[int(s)], int(d)) for g, s, d in rows]
            assert one_by_one.bit_generator.state == ahead.bit_generator.state


def episodes_started(env: MinigridVecEnv, steps: int) -> list[list[tuple[int, int]]]:
    """Each env's (pose, goal) at reset and after each of `steps` steps of `done` (which ends
    every episode at once, so every step starts a new one)."""
    starts = [[(int(p), int(g))] for p, g in zip(env.pose, env.goal)]
    for _ in range(steps):
        env.step(np.full(env.num_envs, DONE, dtype=np.int64))
        for mine, p, g in zip(starts, env.pose, env.goal):
            mine.append((int(p), int(g)))
    return starts


@pytest.mark.parametrize("map_id", ["open", "late_explore"])  # a 9-cell and a one-cell start region
def test_the_vector_env_starts_the_episodes_draw_episode_gives_across_refills(map_id):
    spec, seeds = MAPS[map_id], [np.random.SeedSequence([3, 0, j]) for j in range(5)]
    env = MinigridVecEnv(map_id, seeds)
    env.reset()
    steps = 2 * DRAWS_AHEAD + 3
    got = episodes_started(env, steps)
    for seed, mine in zip(seeds, got):
        twin = make_generator(seed)
        assert mine == [(pose_of(spec, s), s.goal_index) for s in (draw_episode(twin, spec) for _ in range(steps + 1))]
    assert len({tuple(m) for m in got}) == len(got)  # a control: the envs' episodes differ


def test_a_saved_state_continues_exactly_with_its_unused_draws():
    seeds = [np.random.SeedSequence([5, 0, j]) for j in range(6)]
    uninterrupted, saved = MinigridVecEnv("open", seeds), MinigridVecEnv("open", seeds)
    rng = np.random.default_rng(0)
    for env in (uninterrupted, saved):
        env.reset()
    for _ in range(7):  # some envs part-way through their drawn-ahead starts
        actions = rng.integers(0, NUM_ACTIONS, size=6)
        uninterrupted.step(actions)
        saved.step(actions)
    state = saved.state_dict()
    assert 0 < state["draws_used"].min() and state["draws_used"].max() < DRAWS_AHEAD
    resumed = MinigridVecEnv("open", [np.random.SeedSequence([99, 0, j]) for j in range(6)])  # other seeds
    resumed.load_state_dict(state)
    assert episodes_started(resumed, 40) == episodes_started(uninterrupted, 40)


def test_a_state_saved_before_draws_were_kept_ahead_continues_from_its_generator():
    """A checkpoint of an earlier igx holds the generators as they stood after their last episode's
    draws and no drawn-ahead starts: it must go on with the episodes those generators give next."""
    spec, seeds = MAPS["open"], [np.random.SeedSequence([8, 0, j]) for j in range(4)]
    twins = [make_generator(s) for s in seeds]
    for twin in twins:
        for _ in range(3):  # three episodes started before the checkpoint
            draw_episode(twin, spec)
    env = MinigridVecEnv("open", seeds)
    env.reset()
    state = env.state_dict()
    del state["episode_draws"], state["draws_used"]
    state["rng_states"] = [twin.bit_generator.state for twin in twins]
    env.load_state_dict(state)
    got = episodes_started(env, 20)
    for twin, mine in zip(twins, got):
        assert mine[1:] == [(pose_of(spec, s), s.goal_index) for s in (draw_episode(twin, spec) for _ in range(20))]
