"""The catalog: order, stored exact values (recomputed here), name resolution and make_vec."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import environments
from environments import catalog, exact
from environments.catalog import UnknownEnvironment, get_env_info, list_envs, make_vec, resolve_env_id
from environments.graph.vector import GraphVecEnv
from environments.minigrid.maps import MAPS
from environments.minigrid.vector import MinigridVecEnv

MINIGRID_IDS = ["single_branch", "backtrack_1", "backtrack_2", "early_explore_1", "early_explore_2",
                "early_explore_3", "late_explore", "open"]
GRAPH_IDS = ["example_1", "example_2", "example_3", "example_4"]
VIZDOOM_IDS = ["monster_room_1", "monster_room_2"]


def test_order_is_the_eight_maps_then_the_four_examples_then_vizdoom():
    assert [info.id for info in list_envs()] == MINIGRID_IDS + GRAPH_IDS + VIZDOOM_IDS


@pytest.mark.parametrize("env_id", MINIGRID_IDS + GRAPH_IDS)
def test_stored_values_equal_the_dynamic_programs(env_id):
    info = get_env_info(env_id)
    assert info.v_expert == pytest.approx(exact.expert_value(env_id), abs=1e-6)
    assert info.v_agent_optimal == pytest.approx(exact.agent_optimal_value(env_id), abs=1e-6)
    assert info.gap == pytest.approx(info.v_expert - info.v_agent_optimal)
    assert set(catalog.EXACT_VALUES) == set(MINIGRID_IDS + GRAPH_IDS)


def test_minigrid_rows():
    info = get_env_info("late_explore")
    assert (info.paper_name, info.gym_id, info.family) == ("Late Explore", "igx/LateExplore-v0", "minigrid")
    assert (info.max_steps, info.size, info.num_actions) == (162, "9x9", 7)
    assert info.aliases == ("ImpossiblyGood-ExampleFour-9x9-v0", "ImpossiblyGood-LateExplore-v0")
    assert get_env_info("single_branch").size == "7x7" and get_env_info("single_branch").max_steps == 98
    assert all(get_env_info(m).aliases == MAPS[m].aliases for m in MINIGRID_IDS)


def test_graph_rows():
    info = get_env_info("example_4")
    assert (info.paper_name, info.gym_id, info.family) == ("Example IV", "igx/GraphExample4-v0", "graph")
    assert (info.max_steps, info.size, info.num_actions, info.aliases) == (20, "3 nodes + 2 terminals", 3, ())
    assert info.v_expert == 0.98 and info.v_agent_optimal == 0.96


def test_vizdoom_rows_have_no_exact_values_but_a_measured_expert():
    info = get_env_info("ImpossiblyGoodVizDoomMonsterHall-v0")
    assert (info.id, info.family, info.max_steps, info.num_actions) == ("monster_room_2", "vizdoom", 72, 4)
    assert info.v_expert is None and info.v_agent_optimal is None and info.gap is None
    assert info.expert_success_rate == 1.0 and info.expert_success_interval[0] > 0.95


@pytest.mark.parametrize(
    "name, env_id",
    [
        ("late_explore", "late_explore"),
        ("Late_Explore", "late_explore"),
        ("igx/LateExplore-v0", "late_explore"),
        ("ImpossiblyGood-ExampleFour-9x9-v0", "late_explore"),
        ("ImpossiblyGood-LateExplore-v0", "late_explore"),
        ("ImpossiblyGood-Backtrack1-v0", "backtrack_1"),
        ("EXAMPLE_3", "example_3"),
        ("igx/GraphExample3-v0", "example_3"),
    ],
)
def test_resolve_accepts_every_spelling(name, env_id):
    assert resolve_env_id(name) == env_id


def test_no_two_environments_share_a_name():
    names = [n.lower() for info in list_envs() for n in (info.id, info.gym_id, *info.aliases)]
    assert len(names) == len(set(names))


@pytest.mark.parametrize("name, nearest", [("late_explor", "late_explore"), ("exampel_4", "example_4"),
                                           ("igx/LateExplor-v0", "late_explore"), ("Backtrak_2", "backtrack_2")])
def test_unknown_name_says_what_exists_and_suggests_the_nearest(name, nearest):
    with pytest.raises(UnknownEnvironment) as raised:
        get_env_info(name)
    error = raised.value
    assert isinstance(error, KeyError)
    assert error.nearest == nearest
    message = str(error)
    assert repr(name) in message and f"did you mean {nearest!r}" in message
    assert all(env_id in message for env_id in MINIGRID_IDS + GRAPH_IDS + VIZDOOM_IDS)


def test_a_name_like_nothing_gets_no_suggestion():
    with pytest.raises(UnknownEnvironment) as raised:
        resolve_env_id("xyz")
    assert raised.value.nearest is None and "did you mean" not in str(raised.value)
    assert "valid ids: single_branch, backtrack_1" in str(raised.value)


def test_make_vec_dispatches_by_family():
    graph = make_vec("igx/GraphExample2-v0", [0, 1, 2])
    assert isinstance(graph, GraphVecEnv) and graph.num_envs == 3 and graph.num_actions == 3
    minigrid = make_vec("ImpossiblyGood-Open-v0", [np.random.SeedSequence([0, 0, i]) for i in range(2)])
    assert isinstance(minigrid, MinigridVecEnv) and minigrid.num_envs == 2 and minigrid.num_actions == 7
    assert minigrid.reset()["expert"].shape == (2,)


def test_listing_computes_and_imports_nothing_heavy():
    """``igx envs`` must start fast: no DP, no environment built, no torch."""
    probe = (
        "import sys, environments\n"
        "rows = environments.list_envs(); environments.get_env_info('open')\n"
        "heavy = ('torch', 'igx', 'environments.exact', 'environments.minigrid.env', 'vizdoom')\n"
        "assert not [m for m in heavy if m in sys.modules], [m for m in heavy if m in sys.modules]\n"
    )
    package_root = Path(environments.__file__).resolve().parents[1]  # the copy under test, installed or not
    subprocess.run([sys.executable, "-c", probe], check=True, env={**os.environ, "PYTHONPATH": str(package_root)})
