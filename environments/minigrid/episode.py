"""The random draws that start an episode, shared by the gymnasium env and the vectorised env.

Both paths call ``draw_episode`` with the env's own generator, so the same seed gives the same
episode on both. Departure from the original (docs/decisions.md "An episode's start is drawn after
seeding"): the
original drew the goal colour *before* seeding (so ``reset(seed)`` was not deterministic on the first
reset) and placed the agent with Minigrid's ``place_agent`` rejection sampler; igx draws everything
after seeding, in this fixed order, with these exact numpy calls::

    goal_index = rng.integers(2)                   # 0 = red goal, 1 = blue goal
    start_index = rng.integers(len(spec.start_cells))  # uniform over the start region
    direction = rng.integers(4)                    # 0 east, 1 south, 2 west, 3 north

(``rng.integers(1)`` for a one-cell start region is still called, so every map makes three calls.)

``draw_episodes`` draws the next episodes' numbers ahead in one call (the vectorised env keeps them
per env): numpy draws each bounded integer of an array of bounds exactly as it draws a lone one, in
order, so its rows are the numbers that many ``draw_episode`` calls would draw, and the generator
ends in the same state (tests/environments/test_minigrid_episode_draws.py).
The start region of Open is ordered row by row: (3,3), (4,3), (5,3), (3,4), ... as in ``maps.py``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from environments.minigrid.maps import MapSpec


@dataclass(frozen=True)
class EpisodeStart:
    goal_index: int  # index into GOAL_COLORS: 0 red, 1 blue
    start: tuple[int, int]  # (x, y)
    direction: int


def draw_episode(rng: np.random.Generator, spec: MapSpec) -> EpisodeStart:
    goal_index = int(rng.integers(2))
    start_index = int(rng.integers(len(spec.start_cells)))
    direction = int(rng.integers(4))
    return EpisodeStart(goal_index, spec.start_cells[start_index], direction)


DRAWS_PER_EPISODE = 3  # goal_index, start_index, direction


def draw_episodes(rng: np.random.Generator, spec: MapSpec, count: int) -> np.ndarray:
    """The draws of the next `count` episode starts as rows (goal_index, start_index, direction),
    int64 (count, 3): the numbers of `count` successive ``draw_episode`` calls, from one call."""
    return rng.integers(0, draw_bounds(len(spec.start_cells), count)).reshape(count, DRAWS_PER_EPISODE)


@functools.cache
def draw_bounds(start_cells: int, count: int) -> np.ndarray:
    """The exclusive upper bounds of `count` episodes' draws, in draw order (read only)."""
    bounds = np.tile(np.array([2, start_cells, 4], dtype=np.int64), count)
    bounds.flags.writeable = False
    return bounds
