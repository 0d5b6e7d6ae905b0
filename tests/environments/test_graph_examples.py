"""The four graphs are the ones of docs/decisions.md "The Section 4 examples as exact environments":
edges, terminals, reveals and expert labels."""

import numpy as np
import pytest

from environments.graph.examples import EXAMPLES, NO_ACTION, get_example


def named_edges(example):
    names = example.node_names
    return {names[n]: [names[s] for s in succ] for n, succ in enumerate(example.successors) if succ}


@pytest.mark.parametrize(
    "example_id, edges, paying, reveals",
    [
        ("example_1", {"A": ["B"], "B": ["T0", "T1"]}, ("T0", "T1"), {"B"}),
        ("example_2", {"A": ["B", "C"], "B": ["T0", "A"], "C": ["T1", "A"]}, ("T0", "T1"), {"B", "C"}),
        ("example_3", {"A": ["B", "C", "D"], "D": ["A"]}, ("B", "C"), {"D"}),
        ("example_4", {"A": ["B", "C"], "B": ["T0", "T1", "A"], "C": ["A"]}, ("T0", "T1"), {"C"}),
    ],
)
def test_graph_matches_the_decisions_table(example_id, edges, paying, reveals):
    example = get_example(example_id)
    names = example.node_names
    assert names[0] == "A"
    assert named_edges(example) == edges
    assert tuple(names[t] for t in example.paying_terminal) == paying
    assert {names[n] for n in example.revealing_nodes} == reveals
    assert {names[n] for n in np.flatnonzero(example.is_terminal)} == set(paying)


def test_ids_and_names():
    assert list(EXAMPLES) == ["example_1", "example_2", "example_3", "example_4"]
    assert [e.paper_name for e in EXAMPLES.values()] == ["Example I", "Example II", "Example III", "Example IV"]
    assert [e.gym_id for e in EXAMPLES.values()] == [f"igx/GraphExample{i}-v0" for i in range(1, 5)]
    with pytest.raises(KeyError, match="example_9"):
        get_example("example_9")


def test_missing_successor_stays_put():
    example = get_example("example_1")
    assert example.next_node[0].tolist() == [1, 0, 0]  # A: [B]; actions 1 and 2 stay at A
    terminal = example.paying_terminal[0]
    assert example.next_node[terminal].tolist() == [terminal] * 3


def expert_path(example, x):
    """Node names the expert visits from A knowing X."""
    node, path = 0, ["A"]
    while not example.is_terminal[node]:
        node = int(example.next_node[node, example.expert_action[x, node]])
        path.append(example.node_names[node])
    return path


@pytest.mark.parametrize(
    "example_id, path_x0, path_x1",
    [
        ("example_1", ["A", "B", "T0"], ["A", "B", "T1"]),
        ("example_2", ["A", "B", "T0"], ["A", "C", "T1"]),
        ("example_3", ["A", "B"], ["A", "C"]),
        ("example_4", ["A", "B", "T0"], ["A", "B", "T1"]),
    ],
)
def test_expert_takes_the_shortest_path(example_id, path_x0, path_x1):
    example = get_example(example_id)
    assert expert_path(example, 0) == path_x0
    assert expert_path(example, 1) == path_x1


def test_expert_off_its_path_backtracks_and_labels_terminals_with_no_action():
    example = get_example("example_2")
    b, c = 1, 2
    assert example.expert_action[1, b] == 1  # at B with X = 1: back to A
    assert example.expert_action[0, c] == 1  # at C with X = 0: back to A
    for terminal in example.terminals:
        assert example.expert_action[:, terminal].tolist() == [NO_ACTION, NO_ACTION]
    example_3 = get_example("example_3")
    assert example_3.expert_action[:, 3].tolist() == [0, 0]  # at D: the only way, back to A


def test_sizes():
    assert get_example("example_1").size == "2 nodes + 2 terminals"
    assert get_example("example_2").size == "3 nodes + 2 terminals"
    assert get_example("example_3").size == "2 nodes + 2 terminals"
    assert get_example("example_4").size == "3 nodes + 2 terminals"
