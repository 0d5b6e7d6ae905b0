"""Pictures and text of the maps: the ASCII of docs/reference.md, a Figure-3 style PNG, the expert's plan.

matplotlib is imported only inside ``save_map_png``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from environments.minigrid.encoding import encode_map, passable_of_encoding
from environments.minigrid.expert import DONE, bfs_expert_path, next_pose
from environments.minigrid.maps import GOAL_COLORS, get_map

ACTION_NAMES = ("left", "right", "forward", "pickup", "drop", "toggle", "done")
NORTH = 3  # the original's inset diagrams turn the agent to face north before rendering


def map_text(map_id: str, coordinates: bool = True) -> str:
    """The map as the ASCII of docs/reference.md "Minigrid maps" (legend in ``maps.py``)."""
    return get_map(map_id).text(coordinates=coordinates)


def expert_poses(map_id: str, goal_color: str, start: tuple[int, int] | None = None,
                 direction: int = NORTH) -> tuple[list[tuple[int, int, int]], list[int]]:
    """The expert's episode on the pristine map: the poses it visits and its actions (ending ``done``)."""
    spec = get_map(map_id)
    passable = passable_of_encoding(encode_map(spec, 0))
    x, y = start if start is not None else spec.start_cells[0]
    actions = bfs_expert_path(passable, (x, y, direction), spec.door(goal_color))
    poses = [(x, y, direction)]
    for action in actions[:-1]:
        poses.append(next_pose(passable, poses[-1], action))
    assert actions[-1] == DONE
    return poses, actions


def expert_path_text(map_id: str, goal_color: str, start: tuple[int, int] | None = None,
                     direction: int = NORTH) -> str:
    """The expert's actions from ``start`` (default: the first start cell), facing ``direction``."""
    _, actions = expert_poses(map_id, goal_color, start, direction)
    return " ".join(ACTION_NAMES[a] for a in actions)


def map_image(map_id: str, goal_color: str, tile_size: int = 32, direction: int = NORTH) -> np.ndarray:
    """Minigrid's rendering of the map for one goal colour, start region highlighted, agent at the
    first start cell facing ``direction``: uint8 (H * tile, W * tile, 3)."""
    from environments.minigrid.env import build_grid

    spec = get_map(map_id)
    highlight = np.zeros((spec.width, spec.height), dtype=bool)
    for x, y in spec.start_cells:
        highlight[x, y] = True
    grid = build_grid(spec, goal_color)
    return grid.render(tile_size, agent_pos=spec.start_cells[0], agent_dir=direction, highlight_mask=highlight)


def save_map_png(map_id: str, path: str | Path, tile_size: int = 32) -> Path:
    """A two-panel picture in the style of the paper's Figure 3: red goal (left), blue goal (right).

    Each panel is Minigrid's rendering with the start region highlighted, the goal door ringed in
    gold and the expert's path from the first start cell (facing north) drawn as a line.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    spec = get_map(map_id)
    figure, axes = plt.subplots(1, 2, figsize=(2 * spec.width * 0.55 + 0.6, spec.height * 0.55 + 0.8))
    for ax, color in zip(axes, GOAL_COLORS):
        _draw_panel(ax, map_id, color, tile_size)
    figure.suptitle(f"{spec.paper_name} ({spec.gym_id})")
    figure.tight_layout()
    path = Path(path)
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path


def _draw_panel(ax, map_id: str, goal_color: str, tile_size: int) -> None:
    spec = get_map(map_id)
    ax.imshow(map_image(map_id, goal_color, tile_size))
    poses, _ = expert_poses(map_id, goal_color)
    centres = np.array([((x + 0.5) * tile_size, (y + 0.5) * tile_size) for x, y, _ in poses])
    ax.plot(centres[:, 0], centres[:, 1], color="white", linewidth=2.5, alpha=0.9)
    ax.plot(centres[-1, 0], centres[-1, 1], marker="o", color="white", markersize=6)
    door_x, door_y = spec.door(goal_color)
    ax.add_patch(_ring(door_x, door_y, tile_size))
    ax.set_title(f"{goal_color} balls: goal = {goal_color} door", fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])


def _ring(x: int, y: int, tile_size: int):
    from matplotlib.patches import Rectangle

    return Rectangle((x * tile_size + 1, y * tile_size + 1), tile_size - 2, tile_size - 2,
                     fill=False, edgecolor="gold", linewidth=3)
