"""Pictures of the Monster Rooms: a top-down map from the geometry, and a first-person frame.

``save_map_png`` needs only matplotlib (imported inside it) and the layout; ``save_first_person_png``
runs the engine (vizdoom) and PIL.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from environments.vizdoom import resolve_vizdoom_id
from environments.vizdoom.geometry import Layout, Pose
from environments.vizdoom.layouts import get_layout
from environments.vizdoom.udmf import feature_on, split_edges

SECTOR_COLORS = {"room": "#eeeeee", "door": "#c8a26a", "window": "#a9d3f5"}
MONSTER_RADIUS = 40  # the Cyberdemon's
FIRST_PERSON_SCALE = 4  # the 84x84 image is drawn 336x336


def save_map_png(env_id: str, path: str | Path) -> Path:
    """Two panels, monster side a (left) and b (right): sectors, walls, doors, windows, exits, the
    start pose, both monster spots (this side's filled), and this side's waypoints with arrows to
    their targets (squares ask for USE, crosses mark the monster-side door)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    layout = get_layout(resolve_vizdoom_id(env_id))
    xs, ys = zip(*(p for sector in layout.sectors for p in sector.outline))
    aspect = (max(ys) - min(ys)) / (max(xs) - min(xs))
    figure, axes = plt.subplots(1, 2, figsize=(14, 7 * aspect + 1.2))
    for side, ax in enumerate(axes):
        _draw_geometry(ax, layout)
        _draw_things(ax, layout, side)
        _draw_waypoints(ax, layout, side)
        ax.set_title(f"side {side} (map \"{layout.side_names[side]}\"): monster "
                     f"{_compass(layout.monsters[side], layout.start)}")
        ax.set_aspect("equal")
        ax.grid(True, linewidth=0.3, alpha=0.5)
    figure.suptitle(f"{layout.id}: walls black, doors brown, windows blue, exits green")
    figure.tight_layout()
    path = Path(path)
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path


def _draw_geometry(ax, layout: Layout) -> None:
    for sector in layout.sectors:
        xs, ys = zip(*sector.outline)
        ax.fill(xs, ys, color=SECTOR_COLORS[sector.kind], zorder=0)
    for piece, uses in split_edges(layout).items():
        a, b = uses[0][1], uses[0][2]
        kinds = {layout.sectors[index].kind for index, _, _ in uses}
        if len(uses) == 1:
            feature = feature_on(layout, a, b)
            style = ("green", 5) if feature is not None and feature.exit else ("black", 2)
        elif "door" in kinds:
            style = ("#8b5a2b", 4)
        elif "window" in kinds:
            style = ("#1f77b4", 4)
        else:
            style = ("#bbbbbb", 0.8)  # an open boundary between two rooms
        ax.plot([a[0], b[0]], [a[1], b[1]], color=style[0], linewidth=style[1], zorder=1)


def _draw_things(ax, layout: Layout, side: int) -> None:
    import matplotlib.patches as patches

    _draw_pose(ax, layout.start, "tab:green", "start")
    for index, monster in enumerate(layout.monsters):
        filled = index == side
        ax.add_patch(patches.Circle(monster.position, MONSTER_RADIUS, fill=filled, alpha=0.6 if filled else 1,
                                    color="tab:red", linestyle="-" if filled else "--", zorder=3))
        if filled:
            _draw_pose(ax, monster, "darkred", "monster")


def _draw_pose(ax, pose: Pose, color: str, label: str) -> None:
    dx, dy = 28 * math.cos(math.radians(pose.angle)), 28 * math.sin(math.radians(pose.angle))
    ax.arrow(pose.x, pose.y, dx, dy, width=4, color=color, zorder=4, length_includes_head=True)
    ax.annotate(label, pose.position, textcoords="offset points", xytext=(6, -14), color=color, fontsize=9)


def _draw_waypoints(ax, layout: Layout, side: int) -> None:
    waypoints = {w.name: w for w in layout.waypoints[side]}
    for w in waypoints.values():
        if not w.listed:
            continue
        marker = "s" if w.use else ("X" if w.bad_door else "o")
        color = "tab:orange" if w.use else ("tab:red" if w.bad_door else "tab:purple")
        ax.plot(*w.position, marker=marker, color=color, markersize=8, zorder=5)
        ax.annotate(w.name, w.position, textcoords="offset points", xytext=(5, 5), fontsize=9, zorder=6)
        target = waypoints[w.target].position
        ax.annotate("", xy=target, xytext=w.position, zorder=5,
                    arrowprops=dict(arrowstyle="->", color=color, linewidth=1.2, shrinkA=5, shrinkB=5))


def _compass(monster: Pose, start: Pose) -> str:
    dx, dy = monster.x - start.x, monster.y - start.y
    return ("east" if dx > 0 else "west") if abs(dx) >= abs(dy) else ("north" if dy > 0 else "south")


def first_person_frames(env_id: str, side: int = 0, seed: int = 0, actions: tuple[int, ...] = ()):
    """(84x84 observation, 320x240 RGB screen) after a reset on ``side`` and ``actions``."""
    from environments.vizdoom.env import MonsterRoomEnv

    env = MonsterRoomEnv(env_id, render_mode="rgb_array")
    try:
        obs, _ = env.reset(seed=seed, options={"side": side})
        for action in actions:
            obs, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                break
        return obs["image"][0], env.render()
    finally:
        env.close()


def save_first_person_png(env_id: str, path: str | Path, side: int = 0, seed: int = 0,
                          actions: tuple[int, ...] = (), with_rgb: bool = True) -> Path:
    """The agent's 84x84 grayscale observation upscaled 4x (nearest), with the 320x240 RGB frame
    beside it when ``with_rgb``, after a reset on ``side`` and ``actions``."""
    from PIL import Image

    image, screen = first_person_frames(env_id, side, seed, actions)
    size = image.shape[0] * FIRST_PERSON_SCALE
    gray = Image.fromarray(np.ascontiguousarray(image)).resize((size, size), Image.NEAREST).convert("RGB")
    canvas = Image.new("RGB", (size + (screen.shape[1] + 8 if with_rgb else 0), max(size, screen.shape[0])))
    canvas.paste(gray, (0, 0))
    if with_rgb:
        canvas.paste(Image.fromarray(screen), (size + 8, 0))
    path = Path(path)
    canvas.save(path)
    return path
