"""The geometric description of a Monster Room map: sectors as outlines, feature walls, poses, waypoints.

Everything is in Doom map units: x east, y north, angles in degrees counter-clockwise from east
(0 east, 90 north). A ``Layout`` is plain data; ``environments.vizdoom.udmf`` turns it into UDMF text
and ``environments.vizdoom.render`` draws it. Nothing here imports vizdoom.

Conventions the map builder relies on (and ``Layout.validate`` checks):

* every sector outline is listed **clockwise** (y up), so its interior lies on the right of each
  edge, which is the front side of a linedef walked v1 -> v2;
* sectors do not overlap; where two outlines meet, they share the boundary, and the builder splits
  each edge at every vertex lying on it so that a shared edge becomes one two-sided linedef;
* feature walls (exit switches, landmark textures) name an edge of an outline by its two endpoints,
  which must therefore be outline vertices.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

Point = tuple[float, float]
SectorKind = Literal["room", "door", "window"]
ROOM_FLOOR, ROOM_CEILING = 0, 128


@dataclass(frozen=True)
class Sector:
    """A region of the map. ``kind`` decides how its boundary lines behave (see ``udmf``)."""

    name: str
    outline: tuple[Point, ...]  # clockwise, y up
    kind: SectorKind = "room"
    floor: int = ROOM_FLOOR
    ceiling: int = ROOM_CEILING
    wall_texture: str = "STARTAN3"  # one-sided walls of this sector, unless a feature wall overrides
    floor_texture: str = "MFLR8_1"
    ceiling_texture: str = "MFLR8_1"
    light: int = 224


@dataclass(frozen=True)
class FeatureWall:
    """A one-sided wall segment with its own texture; ``exit`` makes it an Exit_Normal switch."""

    start: Point
    end: Point
    texture: str
    exit: bool = False


@dataclass(frozen=True)
class Pose:
    x: float
    y: float
    angle: float  # degrees, 0 east, 90 north

    @property
    def position(self) -> Point:
        return (self.x, self.y)


@dataclass(frozen=True)
class Waypoint:
    """One vertex of the original's Waypointer (docs/reference.md "Waypoint expert").

    ``target`` names the waypoint the expert heads for while this one is the nearest; ``use`` asks
    for USE (door or exit switch) once the heading is right; ``bad_door`` marks the monster-side door.
    A waypoint with ``listed=False`` is only a target (the original's sentinel beyond a wall): it is
    never the nearest vertex.
    """

    name: str
    position: Point
    target: str | None
    use: bool = False
    bad_door: bool = False
    listed: bool = True


@dataclass(frozen=True)
class Layout:
    """One Monster Room: geometry shared by both monster sides, plus what differs per side.

    Side 0 is the original's map "a", side 1 map "b"; ``monsters[side]`` is the Cyberdemon's pose
    and ``waypoints[side]`` the expert's vertex list for that side.
    """

    id: str
    sectors: tuple[Sector, ...]
    features: tuple[FeatureWall, ...]
    start: Pose
    monsters: tuple[Pose, Pose]
    waypoints: tuple[tuple[Waypoint, ...], tuple[Waypoint, ...]]
    side_names: tuple[str, str] = field(default=("a", "b"))

    def sector(self, name: str) -> Sector:
        return next(s for s in self.sectors if s.name == name)

    def validate(self) -> None:
        """Raise ``ValueError`` if an outline is not clockwise or a feature is not an outline edge."""
        for sector in self.sectors:
            if signed_area(sector.outline) >= 0:
                raise ValueError(f"{self.id}: sector {sector.name} is not clockwise (y up)")
        edges = {frozenset(edge) for s in self.sectors for edge in outline_edges(s.outline)}
        for feature in self.features:
            if frozenset((feature.start, feature.end)) not in edges:
                raise ValueError(f"{self.id}: feature {feature.texture} {feature.start}-{feature.end} "
                                 "is no outline edge")
        for side in (0, 1):
            names = {w.name for w in self.waypoints[side]}
            for w in self.waypoints[side]:
                if w.target is not None and w.target not in names:
                    raise ValueError(f"{self.id}: waypoint {w.name} targets unknown {w.target}")


def outline_edges(outline: tuple[Point, ...]) -> list[tuple[Point, Point]]:
    """The closed outline's edges in order, last vertex back to the first."""
    return [(outline[i], outline[(i + 1) % len(outline)]) for i in range(len(outline))]


def signed_area(outline: tuple[Point, ...]) -> float:
    """Shoelace area: positive counter-clockwise, negative clockwise (y up)."""
    return 0.5 * sum(x1 * y2 - x2 * y1 for (x1, y1), (x2, y2) in outline_edges(outline))


def point_in_outline(point: Point, outline: tuple[Point, ...]) -> bool:
    """Even-odd ray casting; points exactly on an edge are not expected."""
    x, y = point
    inside = False
    for (x1, y1), (x2, y2) in outline_edges(outline):
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


def mirror_x_waypoints(waypoints: tuple[Waypoint, ...]) -> tuple[Waypoint, ...]:
    """The same vertex list with every x negated (Monster Room 1's map b)."""
    return tuple(replace(w, position=(-w.position[0], w.position[1])) for w in waypoints)
