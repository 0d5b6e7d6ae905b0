"""The four toy graphs of the paper (Figure 1, Examples I-III; Appendix E, Example IV), as data.

The paper only draws them; the rules igx gives them (docs/decisions.md "The Section 4 examples as
exact environments") are:

* the agent starts at node A (index 0) knowing nothing of a hidden ``X ~ Uniform{0, 1}``;
* action ``i`` takes the i-th listed successor; a node with fewer successors leaves the agent where
  it is;
* every step costs ``STEP_COST`` (the step into a terminal included), entering the terminal that
  pays for the episode's X adds ``GOAL_REWARD``; terminals end the episode, ``MAX_STEPS`` truncate it;
* arriving at a revealing node makes the agent's ``knowledge`` equal X for the rest of the episode;
* the expert knows X and takes a shortest path to the rewarding terminal, ties to the lowest action.

Everything the environments and the exact solver need is derived here from the edge lists, as
numpy tables indexed by node (and by X), so the gymnasium env, the vectorised env and the dynamic
program read the very same numbers.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from functools import cached_property

import numpy as np

STEP_COST = 0.01
GOAL_REWARD = 1.0
MAX_STEPS = 20
NUM_ACTIONS = 3  # the largest out-degree over the four graphs
UNKNOWN = 2  # the ``knowledge`` value before X is revealed (0 and 1 are X itself)
START_NODE = 0  # node A
NO_ACTION = 0  # the ``expert`` label where no action is needed (a terminal: the episode is over)


@dataclass(frozen=True)
class GraphExample:
    """One toy graph. Node 0 is the start A; ``successors[n]`` lists n's successors in action order."""

    id: str
    paper_name: str
    gym_id: str
    node_names: tuple[str, ...]
    successors: tuple[tuple[int, ...], ...]
    paying_terminal: tuple[int, int]  # the terminal that pays GOAL_REWARD when X = 0, when X = 1
    revealing_nodes: frozenset[int]

    @property
    def num_nodes(self) -> int:
        return len(self.node_names)

    @property
    def terminals(self) -> frozenset[int]:
        return frozenset(self.paying_terminal)

    @property
    def size(self) -> str:
        """How ``igx envs`` describes the graph's size, e.g. ``"3 nodes + 2 terminals"``."""
        inner = self.num_nodes - len(self.terminals)
        return f"{inner} nodes + {len(self.terminals)} terminals"

    @cached_property
    def next_node(self) -> np.ndarray:
        """int64 (num_nodes, NUM_ACTIONS): where each action leads (a missing successor: stay)."""
        table = np.repeat(np.arange(self.num_nodes, dtype=np.int64)[:, None], NUM_ACTIONS, axis=1)
        for node, succ in enumerate(self.successors):
            table[node, : len(succ)] = succ
        table.setflags(write=False)
        return table

    @cached_property
    def is_terminal(self) -> np.ndarray:
        """bool (num_nodes,)."""
        mask = np.zeros(self.num_nodes, dtype=bool)
        mask[list(self.terminals)] = True
        mask.setflags(write=False)
        return mask

    @cached_property
    def reveals(self) -> np.ndarray:
        """bool (num_nodes,): arriving here shows the agent X."""
        mask = np.zeros(self.num_nodes, dtype=bool)
        mask[list(self.revealing_nodes)] = True
        mask.setflags(write=False)
        return mask

    @cached_property
    def pays(self) -> np.ndarray:
        """bool (2, num_nodes): ``pays[x, n]`` says entering n pays GOAL_REWARD when X = x."""
        mask = np.zeros((2, self.num_nodes), dtype=bool)
        for x, terminal in enumerate(self.paying_terminal):
            mask[x, terminal] = True
        mask.setflags(write=False)
        return mask

    @cached_property
    def expert_action(self) -> np.ndarray:
        """int64 (2, num_nodes): the expert's action knowing X (``NO_ACTION`` on terminals)."""
        table = np.full((2, self.num_nodes), NO_ACTION, dtype=np.int64)
        for x, goal in enumerate(self.paying_terminal):
            distance = self._steps_to(goal)
            for node in range(self.num_nodes):
                if not self.is_terminal[node]:
                    table[x, node] = _first_shortest_action(self.successors[node], distance)
        table.setflags(write=False)
        return table

    def _steps_to(self, goal: int) -> dict[int, int]:
        """Fewest steps from each node that can reach ``goal`` (BFS on reversed edges, not through terminals)."""
        predecessors: dict[int, list[int]] = {n: [] for n in range(self.num_nodes)}
        for node, succ in enumerate(self.successors):
            for nxt in succ:
                predecessors[nxt].append(node)
        distance = {goal: 0}
        frontier = deque([goal])
        while frontier:
            node = frontier.popleft()
            for prev in predecessors[node]:
                if prev not in distance and not self.is_terminal[prev]:
                    distance[prev] = distance[node] + 1
                    frontier.append(prev)
        return distance


def _first_shortest_action(successors: tuple[int, ...], distance: dict[int, int]) -> int:
    """The lowest action index whose successor is closest to the goal (``min`` keeps the first tie)."""
    reachable = [action for action, nxt in enumerate(successors) if nxt in distance]
    if not reachable:
        raise ValueError("a graph example has a node from which the paying terminal is unreachable")
    return min(reachable, key=lambda action: distance[successors[action]])


def _example(
    id: str, number: int, roman: str, edges: dict[str, list[str]], pays: tuple[str, str], reveals: set[str]
) -> GraphExample:
    """Builds a GraphExample from named edges; nodes are numbered in order of first mention, A first."""
    names: list[str] = []
    for node, succ in edges.items():
        for name in (node, *succ):
            if name not in names:
                names.append(name)
    index = {name: i for i, name in enumerate(names)}
    return GraphExample(
        id=id,
        paper_name=f"Example {roman}",
        gym_id=f"igx/GraphExample{number}-v0",
        node_names=tuple(names),
        successors=tuple(tuple(index[s] for s in edges.get(name, [])) for name in names),
        paying_terminal=(index[pays[0]], index[pays[1]]),
        revealing_nodes=frozenset(index[name] for name in reveals),
    )


# The edge lists and reveals of the table in docs/decisions.md "The Section 4 examples as exact
# environments", in successor order.
EXAMPLES: dict[str, GraphExample] = {
    example.id: example
    for example in (
        # I: X shows at B, on the way to both terminals: the expert's path is agent-optimal.
        _example("example_1", 1, "I", {"A": ["B"], "B": ["T0", "T1"]}, ("T0", "T1"), {"B"}),
        # II: a blind first step; a wrong guess backtracks through A to the other branch.
        _example(
            "example_2", 2, "II", {"A": ["B", "C"], "B": ["T0", "A"], "C": ["T1", "A"]}, ("T0", "T1"), {"B", "C"}
        ),
        # III: B and C are the terminals; X shows only at the side node D.
        _example("example_3", 3, "III", {"A": ["B", "C", "D"], "D": ["A"]}, ("B", "C"), {"D"}),
        # IV (Appendix E): the expert goes A->B; the agent must detour A->C->A first.
        _example("example_4", 4, "IV", {"A": ["B", "C"], "B": ["T0", "T1", "A"], "C": ["A"]}, ("T0", "T1"), {"C"}),
    )
}


def get_example(example_id: str) -> GraphExample:
    try:
        return EXAMPLES[example_id]
    except KeyError:
        raise KeyError(f"unknown graph example {example_id!r}; known: {', '.join(EXAMPLES)}") from None
