"""The BFS expert: the per-layout table equals the reference search on every pose; the tables that
restate Minigrid's encoding and occlusion equal Minigrid's own."""

import numpy as np
import pytest

from environments.minigrid.encoding import BALL, COLOR_TO_IDX, DOOR, EMPTY, UNSEEN, WALL, encode_map, passable_of_encoding
from environments.minigrid.expert import (
    DONE, FORWARD, LEFT, RIGHT, bfs_expert_action, bfs_expert_path, expert_action_table, passable_of_grid,
)
from environments.minigrid.maps import GOAL_COLORS, MAPS
from environments.minigrid.tables import VISIBILITY, map_tables


def interior_poses(spec, passable):
    return [(x, y, d) for x in range(1, spec.width - 1) for y in range(1, spec.height - 1)
            if passable[x, y] for d in range(4)]


def assert_table_matches_search(spec, passable):
    for color in GOAL_COLORS:
        door = spec.door(color)
        table = expert_action_table(passable, door)
        for pose in interior_poses(spec, passable):
            assert table[pose] == bfs_expert_path(passable, pose, door)[0], (spec.id, color, pose)


@pytest.mark.parametrize("map_id", list(MAPS))
def test_table_equals_reference_search_on_pristine_and_changed_layouts(map_id):
    spec = MAPS[map_id]
    passable = passable_of_encoding(encode_map(spec, 0))
    assert_table_matches_search(spec, passable)
    rng = np.random.default_rng(len(map_id))
    free = np.argwhere(passable)
    for _ in range(4):  # balls picked up (cells freed) and dropped elsewhere (cells blocked)
        changed = passable.copy()
        for x, y in spec.balls:
            changed[x, y] = True
        for x, y in free[rng.choice(len(free), size=2, replace=False)]:
            changed[x, y] = False
        assert_table_matches_search(spec, changed)
    opened = passable.copy()
    opened[spec.red_door] = True  # a toggled door becomes passable (seen in the final observation)
    assert_table_matches_search(spec, opened)


def test_expert_path_is_lexicographically_smallest_shortest():
    spec = MAPS["single_branch"]
    passable = passable_of_encoding(encode_map(spec, 0))
    assert bfs_expert_path(passable, (1, 3, 3), spec.red_door) == [RIGHT, FORWARD, FORWARD, FORWARD, FORWARD,
                                                                 LEFT, FORWARD, DONE]
    # Facing west, both turns lead to an equally short path; left wins the tie.
    assert bfs_expert_path(passable, (3, 3, 2), spec.red_door)[0] == LEFT


def test_expert_says_done_next_to_the_goal_and_when_no_path_exists():
    spec = MAPS["single_branch"]
    passable = passable_of_encoding(encode_map(spec, 0))
    assert bfs_expert_action(passable, (5, 2, 1), spec.red_door) == DONE  # below the red door, any heading
    blocked = passable.copy()
    blocked[5, 3] = False  # a ball dropped at the corridor's end cuts both doors off
    assert bfs_expert_action(blocked, (3, 3, 0), spec.red_door) == DONE
    assert bfs_expert_action(blocked, (3, 3, 0), spec.blue_door) == DONE


def test_expert_never_picks_up_drops_or_toggles():
    for spec in MAPS.values():
        passable = passable_of_encoding(encode_map(spec, 0))
        for color in GOAL_COLORS:
            assert set(np.unique(expert_action_table(passable, spec.door(color)))) <= {LEFT, RIGHT, FORWARD, DONE}


def test_encoding_constants_equal_minigrids():
    from minigrid.core.constants import COLOR_TO_IDX as MINIGRID_COLORS, OBJECT_TO_IDX

    assert COLOR_TO_IDX == MINIGRID_COLORS
    assert (UNSEEN, EMPTY, WALL, DOOR, BALL) == tuple(OBJECT_TO_IDX[k] for k in ("unseen", "empty", "wall", "door", "ball"))


@pytest.mark.parametrize("map_id", list(MAPS))
def test_encoded_map_equals_minigrid_grid(map_id):
    from environments.minigrid.env import build_grid

    spec = MAPS[map_id]
    for goal_index, color in enumerate(GOAL_COLORS):
        grid = build_grid(spec, color)
        assert np.array_equal(encode_map(spec, goal_index), grid.encode())
        assert np.array_equal(passable_of_grid(grid), passable_of_encoding(grid.encode()))
    tables = map_tables(map_id)
    passable = tables.pristine_passable.reshape(spec.width, spec.height)
    for goal_index, color in enumerate(GOAL_COLORS):
        assert np.array_equal(tables.pristine_expert[goal_index],
                              expert_action_table(passable, spec.door(color)).reshape(-1))


def test_visibility_table_equals_minigrid_process_vis():
    from minigrid.core.grid import Grid
    from minigrid.core.world_object import Wall

    for pattern in range(512):
        grid = Grid(3, 3)
        for k in range(9):
            if (pattern >> k) & 1 and k != 5:  # view cell 5 is the agent's own (never opaque)
                grid.set(k // 3, k % 3, Wall())
        if (pattern >> 5) & 1:
            continue
        assert np.array_equal(grid.process_vis(agent_pos=(1, 2)).reshape(-1), VISIBILITY[pattern]), pattern
