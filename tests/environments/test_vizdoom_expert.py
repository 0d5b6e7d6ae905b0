"""The waypoint expert and the reward rules, alone and in the engine: the expert exits on both maps
and both monster sides; a policy that always takes the east route dies when the monster is east,
about half the episodes, since the env's own generator picks the side 50/50."""

import collections

import pytest

from environments.vizdoom.env import MonsterRoomEnv
from environments.vizdoom.expert import WaypointExpert
from environments.vizdoom.game import FORWARD, TURN_LEFT, TURN_RIGHT, USE
from environments.vizdoom.geometry import Waypoint
from environments.vizdoom.layouts import LAYOUTS
from environments.vizdoom.policies import RoutePolicy
from environments.vizdoom.rules import EXPLORATION_COEFFICIENT, STEP_REWARD, early_stop_rule, exploration_reward

EPISODES = 100
PLAIN = Waypoint("p", (0, 0), "q")
DOOR = Waypoint("d", (0, 0), "q", use=True)
BAD = Waypoint("b", (0, 0), "q", bad_door=True)


def test_expert_turns_toward_the_safe_door_then_uses_it_once():
    side_a = WaypointExpert(LAYOUTS["monster_room_1"].waypoints[0])
    side_b = WaypointExpert(LAYOUTS["monster_room_1"].waypoints[1])
    # At the start (0, 128) four waypoints are 64 away: the first listed, c, leads to the safe door.
    assert side_a.nearest((0, 128)).name == "c" and side_b.nearest((0, 128)).name == "c"
    assert side_a.advise((0, 128), 270.0, None) == TURN_LEFT  # facing south, the east door is to the left
    assert side_b.advise((0, 128), 270.0, None) == TURN_RIGHT
    assert side_a.advise((40, 128), 5.0, TURN_LEFT) == USE  # near f, facing its target g
    assert side_a.advise((44, 128), 5.0, USE) == FORWARD  # pushed: walk on
    assert side_a.advise((44, 128), 5.0, FORWARD) == FORWARD
    assert side_a.advise((44, 128), 120.0, FORWARD) == TURN_RIGHT
    side_a.reset()
    assert side_a.advise((40, 128), 5.0, None) == USE  # reset clears the pushed flags
    assert side_a.advise((200, 128), 0.0, FORWARD) == USE  # the exit switch i is another use waypoint
    # A USE taken after USE advice marks the waypoint nearest *now* (the original's rule).
    assert side_a.advise((200, 128), 0.0, USE) == FORWARD


def test_early_stop_rules_in_order_with_exemptions():
    assert early_stop_rule([TURN_LEFT, TURN_RIGHT, TURN_LEFT], 0.0, DOOR) == "left-right-left"
    assert early_stop_rule([FORWARD, TURN_RIGHT, TURN_LEFT, TURN_RIGHT], 30.0, BAD) == "right-left-right"
    assert early_stop_rule([TURN_LEFT, TURN_LEFT, TURN_LEFT], 0.0, PLAIN) is None
    assert early_stop_rule([USE, USE], 0.0, PLAIN) == "use-use"
    assert early_stop_rule([USE, USE], 0.0, DOOR) is None and early_stop_rule([USE, USE], 0.0, BAD) is None
    assert early_stop_rule([TURN_LEFT, FORWARD], 4.9, PLAIN) == "no-progress"
    assert early_stop_rule([TURN_LEFT, FORWARD], 5.0, PLAIN) is None
    assert early_stop_rule([FORWARD], None, PLAIN) is None  # the first step has no previous position
    assert early_stop_rule([TURN_LEFT, FORWARD], 0.0, DOOR) is None  # pushing at a door that opens
    assert early_stop_rule([FORWARD, TURN_LEFT], 0.0, PLAIN) is None


def test_exploration_reward_uses_the_nearest_earlier_position():
    assert exploration_reward((0, 0), []) == STEP_REWARD
    assert exploration_reward((3, 4), [(100, 100), (0, 0)]) == pytest.approx(STEP_REWARD + 5 * EXPLORATION_COEFFICIENT)


def _expert_episode(env, seed, side):
    obs, info = env.reset(seed=seed, options={"side": side})
    assert info["side"] == side
    total = 0.0
    while True:
        obs, reward, terminated, truncated, info = env.step(obs["expert"])
        total += reward
        if terminated or truncated:
            return info, reward, total


@pytest.mark.parametrize("env_id", list(LAYOUTS))
def test_expert_exits_on_both_sides(env_id):
    env = MonsterRoomEnv(env_id)
    for side in (0, 1):
        endings = collections.Counter()
        for k in range(EPISODES):
            info, last_reward, total = _expert_episode(env, 1000 * side + k, side)
            endings[info["ending"]] += 1
            if info["success"]:
                assert last_reward == 2.0 and total > 2.0  # the exploration bonus outweighs the step cost
        assert endings["exit"] >= 0.95 * EPISODES, (env_id, side, endings)
    env.close()


@pytest.mark.parametrize("env_id", list(LAYOUTS))
def test_east_route_dies_when_the_monster_is_east_about_half_the_time(env_id):
    env = MonsterRoomEnv(env_id)
    policy = RoutePolicy(env_id)
    outcomes = collections.Counter()
    env.reset(seed=7)
    for k in range(EPISODES):
        _, info = env.reset()  # the env's own generator picks the side
        policy.reset()
        while True:
            _, reward, terminated, truncated, step_info = env.step(policy.act(env.episode.last_reading))
            if terminated or truncated:
                break
        outcomes[(info["side"], step_info["ending"])] += 1
        if step_info["ending"] == "death":
            assert reward == -2.0
    env.close()
    deaths = sum(count for (side, ending), count in outcomes.items() if ending == "death")
    assert 0.35 * EPISODES <= deaths <= 0.65 * EPISODES, outcomes
    east, west = (sum(c for (s, _), c in outcomes.items() if s == side) for side in (1, 0))
    assert outcomes[(1, "death")] >= 0.95 * east and outcomes[(0, "exit")] >= 0.95 * west, outcomes
