"""Rewards and early termination (docs/reference.md "ViZDoom rewards and endings", with the
departures of docs/decisions.md).

Per step, in this order:

1. **death** (the engine says the player is dead, or health fell below its start value): -2,
   terminated. Any health loss is death; the WAD's 1000-damage rocket makes the engine agree
   (docs/decisions.md "One hit kills"). (The original tested the engine's death penalty or
   HITS_TAKEN, which are unreliable with such rockets.)
2. **exit** (the engine ended the episode and the player is alive; the engine has no timeout):
   +2, terminated, a success. Departure (docs/decisions.md "An exit at any step pays +2"): an
   exit at any step pays +2; the original paid 0 after step 68.
3. **early stop**, the first matching rule: (a) the last three actions are L, R, L; (b) R, L, R;
   (c) the last two are USE, USE, unless the nearest waypoint is flagged use or bad_door; (d) the
   action is FORWARD, a previous position exists (the spawn position does not count) and the
   player moved less than 5 units from it, unless the nearest waypoint is flagged use or bad_door.
   -0.05, terminated. The original checked these before death and exit: death still wins here
   (it paid -2 either way), and an exit cannot coincide with a rule (exits take a USE press, rule
   (c)'s second USE is a held button the engine ignores, and rules (a), (b), (d) need other
   actions), so outcomes match.
4. **time limit** (``MAX_STEPS`` = 72 actions): 0, **truncated** (as igx's Minigrid limit, so a
   learner bootstraps through it; the original called it done).
5. otherwise ``-0.001 + 0.0005 * min_j |p_t - p_j|`` over the positions after each earlier step of
   the episode (none on the first step: the spawn position is not recorded).

The nearest waypoint of rules (c) and (d) is the one nearest the position after the step.
"""

from __future__ import annotations

import math
from typing import Sequence

from environments.vizdoom.game import FORWARD, TURN_LEFT, TURN_RIGHT, USE
from environments.vizdoom.geometry import Point, Waypoint

MAX_STEPS = 72
EXIT_REWARD, DEATH_REWARD, TIMEOUT_REWARD = 2.0, -2.0, 0.0
EARLY_STOP_REWARD = -0.05
STEP_REWARD, EXPLORATION_COEFFICIENT = -0.001, 0.0005
NO_PROGRESS_DISTANCE = 5.0
_DITHERS = ((TURN_LEFT, TURN_RIGHT, TURN_LEFT), (TURN_RIGHT, TURN_LEFT, TURN_RIGHT))


def early_stop_rule(actions: Sequence[int], moved: float | None, nearest: Waypoint) -> str | None:
    """The first early-termination rule that fires (``"left-right-left"``, ``"right-left-right"``,
    ``"use-use"``, ``"no-progress"``), or None. ``actions`` ends with the action just taken;
    ``moved`` is the distance from the previous step's position (None on the first step)."""
    last = tuple(actions[-3:])
    if last == _DITHERS[0]:
        return "left-right-left"
    if last == _DITHERS[1]:
        return "right-left-right"
    exempt = nearest.use or nearest.bad_door
    if tuple(actions[-2:]) == (USE, USE) and not exempt:
        return "use-use"
    if actions[-1] == FORWARD and moved is not None and moved < NO_PROGRESS_DISTANCE and not exempt:
        return "no-progress"
    return None


def exploration_reward(position: Point, history: Sequence[Point]) -> float:
    """The ordinary step's reward: the step cost plus the distance to the nearest earlier position."""
    if not history:
        return STEP_REWARD
    nearest = min(math.hypot(position[0] - x, position[1] - y) for x, y in history)
    return STEP_REWARD + EXPLORATION_COEFFICIENT * nearest
