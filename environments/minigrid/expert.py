"""The privileged expert of the Minigrid maps: a breadth-first search over poses (x, y, dir).

Rules (docs/reference.md "Minigrid rules", kept exactly by igx so labels match the original;
docs/decisions.md "The Minigrid expert is the original's search"):

* the search starts from the agent's current pose; the queue is FIFO; a pose is closed when it is
  dequeued (so duplicates may wait in the queue and are skipped when dequeued again);
* the goal test is made on dequeue: the pose's cell is 4-adjacent to the goal door (any heading);
  the path found then ends with ``done``;
* children are pushed in the fixed order left turn, right turn, forward; forward exists only into an
  empty or overlappable cell (walls, balls and closed doors block it; the expert never plans through a
  closed door);
* the expert's action is the path's first action; standing next to the goal door it says ``done``,
  and when the search exhausts (no path, e.g. a ball dropped in a corridor) it also says ``done``;
* it never uses pickup, drop or toggle.

The search reads the *current* grid: a ball picked up or dropped changes what is passable and so
changes the answer.

Two implementations are given. ``bfs_expert_path`` is the reference, written as the rules say; the
gymnasium env uses it. ``expert_action_table`` answers for every pose of a layout at once (the
vectorised env uses it): the search above returns the lexicographically smallest shortest action
sequence under left < right < forward, whose first action is the smallest action leading to a pose one
step closer to the goal, so one reverse breadth-first search from the goal cells gives every answer.
A test checks that the two agree on every pose of every map, pristine and with balls moved.
"""

from __future__ import annotations

from collections import deque
from functools import lru_cache

import numpy as np

LEFT, RIGHT, FORWARD, PICKUP, DROP, TOGGLE, DONE = range(7)
DIR_TO_VEC = ((1, 0), (0, 1), (-1, 0), (0, -1))  # 0 east, 1 south, 2 west, 3 north (Minigrid)
UNREACHABLE = np.iinfo(np.int32).max

Pose = tuple[int, int, int]  # (x, y, dir)


def goal_cells(door: tuple[int, int], width: int, height: int) -> frozenset[tuple[int, int]]:
    """The cells 4-adjacent to the goal door (|dx| + |dy| = 1), where ``done`` pays."""
    x, y = door
    cells = ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1))
    return frozenset((cx, cy) for cx, cy in cells if 0 <= cx < width and 0 <= cy < height)


def children(passable: np.ndarray, pose: Pose) -> list[tuple[int, Pose]]:
    """(action, next pose) for left, right and, if the front cell can be entered, forward."""
    x, y, d = pose
    result = [(LEFT, (x, y, (d - 1) % 4)), (RIGHT, (x, y, (d + 1) % 4))]
    dx, dy = DIR_TO_VEC[d]
    if passable[x + dx, y + dy]:
        result.append((FORWARD, (x + dx, y + dy, d)))
    return result


def bfs_expert_path(passable: np.ndarray, pose: Pose, goal_door: tuple[int, int]) -> list[int]:
    """The reference search: the expert's whole plan from ``pose``, ending with ``done``.

    ``passable[x, y]`` is True where forward may enter (empty or overlappable). Returns ``[DONE]``
    when the agent already stands next to the goal door or when no path exists.
    """
    goals = goal_cells(goal_door, *passable.shape)
    queue: deque[tuple[Pose, tuple[int, ...]]] = deque([(pose, ())])
    closed: set[Pose] = set()
    while queue:
        node, path = queue.popleft()
        if node in closed:
            continue
        closed.add(node)
        if node[:2] in goals:
            return [*path, DONE]
        for action, child in children(passable, node):
            if child not in closed:
                queue.append((child, (*path, action)))
    return [DONE]


def bfs_expert_action(passable: np.ndarray, pose: Pose, goal_door: tuple[int, int]) -> int:
    """The reference expert's action now: the first action of ``bfs_expert_path``."""
    return _cached_bfs_action(passable.tobytes(), passable.shape, pose, goal_door)


@lru_cache(maxsize=65536)
def _cached_bfs_action(passable_bytes: bytes, shape: tuple[int, int], pose: Pose,
                       goal_door: tuple[int, int]) -> int:
    # The answer is a pure function of (layout, pose, goal door); caching it keeps the gymnasium env
    # fast without changing a single label (cache misses run the reference search).
    passable = np.frombuffer(passable_bytes, dtype=bool).reshape(shape)
    return bfs_expert_path(passable, pose, goal_door)[0]


def distances_to_goal(passable: np.ndarray, goal_door: tuple[int, int]) -> np.ndarray:
    """Fewest actions (left/right/forward) from every pose to a goal cell; ``UNREACHABLE`` if none.

    Array (W, H, 4), int32, by a reverse breadth-first search from every pose on a passable goal cell.
    Poses on impassable cells (never occupied by the agent) stay ``UNREACHABLE`` unless they are goal
    poses, which are 0 (the agent can never stand there, so the value is never read).
    """
    width, height = passable.shape
    dist = np.full((width, height, 4), UNREACHABLE, dtype=np.int32)
    queue: deque[Pose] = deque()
    for x, y in goal_cells(goal_door, width, height):
        for d in range(4):
            dist[x, y, d] = 0
            queue.append((x, y, d))
    while queue:
        x, y, d = queue.popleft()
        for parent in _parents(passable, (x, y, d)):
            if dist[parent] == UNREACHABLE:
                dist[parent] = dist[x, y, d] + 1
                queue.append(parent)
    return dist


def _parents(passable: np.ndarray, pose: Pose) -> list[Pose]:
    """Poses from which one action reaches ``pose``: the two turns, and forward from behind."""
    x, y, d = pose
    parents = [(x, y, (d + 1) % 4), (x, y, (d - 1) % 4)]  # left from d+1, right from d-1
    dx, dy = DIR_TO_VEC[d]
    bx, by = x - dx, y - dy
    width, height = passable.shape
    if passable[x, y] and 0 <= bx < width and 0 <= by < height and passable[bx, by]:
        parents.append((bx, by, d))
    return parents


def expert_action_table(passable: np.ndarray, goal_door: tuple[int, int]) -> np.ndarray:
    """The expert's action for every pose of a layout at once: int8 array (W, H, 4).

    Equal to ``bfs_expert_action`` on every pose the agent can occupy: ``done`` at distance 0 or when
    unreachable; otherwise the first of left, right, forward whose next pose is one step closer.
    """
    dist = distances_to_goal(passable, goal_door)
    width, height = passable.shape
    table = np.full((width, height, 4), DONE, dtype=np.int8)
    for x in range(1, width - 1):
        for y in range(1, height - 1):
            for d in range(4):
                here = dist[x, y, d]
                if here == 0 or here == UNREACHABLE:
                    continue
                for action, child in children(passable, (x, y, d)):
                    if dist[child] == here - 1:
                        table[x, y, d] = action
                        break
    return table


def next_pose(passable: np.ndarray, pose: tuple[int, int, int], action: int) -> tuple[int, int, int]:
    """The pose after a turn or a forward move (blocked forward: unchanged)."""
    x, y, d = pose
    if action == LEFT:
        return x, y, (d - 1) % 4
    if action == RIGHT:
        return x, y, (d + 1) % 4
    if action == FORWARD:
        dx, dy = DIR_TO_VEC[d]
        if passable[x + dx, y + dy]:
            return x + dx, y + dy, d
        return pose
    raise ValueError(f"next_pose takes left, right or forward, not action {action}")


def passable_of_grid(grid) -> np.ndarray:
    """``passable[x, y]`` of a ``minigrid.core.grid.Grid``: empty or overlappable (an open door)."""
    cells = [cell is None or cell.can_overlap() for cell in grid.grid]  # row-major: index y*W + x
    return np.array(cells, dtype=bool).reshape(grid.height, grid.width).T.copy()
