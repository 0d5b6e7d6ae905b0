"""A ``Layout`` as a UDMF map (namespace ``zdoom``): vertices, linedefs, sidedefs, sectors, things.

Following docs/reference.md "ViZDoom map recipe" (all verified in ViZDoom 1.3.2):

* Every outline edge is split at each map vertex lying on it, and equal pieces of two outlines
  become **one** two-sided linedef with a sidedef per side. A piece used by one outline is a
  one-sided wall. Because outlines are clockwise, a piece walked as its outline lists it has that
  sector on its right: the linedef's front side.
* Two-sided lines put the room on the front: a door line (room | door) then opens from the room
  side with Door_Open (special 12, tag 0 = the back sector, speed 16, player use, repeatable), and
  shows the door texture as the room side's upper texture. A window line (room | window) is
  ``blocking``, ``blocksight`` and ``blockprojectiles`` and shows the window frame texture above
  and below the opening. A room | room line is an open boundary.
* An exit feature is a one-sided wall with Exit_Normal (special 243) on use.
* Things carry ``skill1``..``skill5``, ``single``, ``coop`` and ``dm``: in the zdoom namespace a thing
  without ``single`` and the current skill's flag does not spawn.

``window_blocks=False`` builds windows without the three blocking flags; it exists only so that a
test can show the window test would catch their absence.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from environments.vizdoom.geometry import FeatureWall, Layout, Point, Sector, outline_edges

DOOR_TEXTURE = "BIGDOOR2"
DOOR_OPEN, DOOR_SPEED = 12, 16
EXIT_NORMAL = 243
PLAYER_START, CYBERDEMON = 1, 16
THING_FLAGS = ("skill1", "skill2", "skill3", "skill4", "skill5", "single", "coop", "dm")


@dataclass
class Linedef:
    v1: int
    v2: int
    front: int  # sidedef index
    back: int | None = None
    fields: dict[str, Any] = field(default_factory=dict)  # flags and specials


@dataclass
class Sidedef:
    sector: int
    textures: dict[str, str] = field(default_factory=dict)  # texturetop / texturemiddle / texturebottom


@dataclass
class UdmfMap:
    vertices: list[Point]
    linedefs: list[Linedef]
    sidedefs: list[Sidedef]
    sectors: list[Sector]
    things: list[dict[str, Any]]


def split_edges(layout: Layout) -> dict[frozenset, list[tuple[int, Point, Point]]]:
    """Every piece of every outline edge after splitting at the vertices lying on it.

    Returns {unordered piece: [(sector index, from, to), ...]} in first-seen order; a shared piece
    lists both sectors, each with its own walking direction.
    """
    points = sorted({p for s in layout.sectors for p in s.outline})
    pieces: dict[frozenset, list[tuple[int, Point, Point]]] = {}
    for index, sector in enumerate(layout.sectors):
        for a, b in outline_edges(sector.outline):
            inner = sorted((p for p in points if _strictly_between(p, a, b)), key=lambda p: _param(p, a, b))
            chain = [a, *inner, b]
            for p, q in zip(chain, chain[1:]):
                pieces.setdefault(frozenset((p, q)), []).append((index, p, q))
    return pieces


def build_map(layout: Layout, side: int, window_blocks: bool = True) -> UdmfMap:
    """The UDMF map of ``layout`` with the monster of ``side`` (0: map a, 1: map b)."""
    layout.validate()
    result = UdmfMap([], [], [], list(layout.sectors), _things(layout, side))
    vertex_index: dict[Point, int] = {}

    def vertex(p: Point) -> int:
        if p not in vertex_index:
            vertex_index[p] = len(result.vertices)
            result.vertices.append(p)
        return vertex_index[p]

    def sidedef(sector: int, **textures: str) -> int:
        result.sidedefs.append(Sidedef(sector, {k: v for k, v in textures.items() if v}))
        return len(result.sidedefs) - 1

    for uses in split_edges(layout).values():
        if len(uses) == 1:
            index, a, b = uses[0]
            line = Linedef(vertex(a), vertex(b), sidedef(index, texturemiddle=_wall_texture(layout, index, a, b)))
            line.fields["blocking"] = True
            _add_exit(layout, a, b, line)
        elif len(uses) == 2:
            line = _two_sided(layout, uses, vertex, sidedef, window_blocks)
        else:
            raise ValueError(f"{layout.id}: edge {uses[0][1]}-{uses[0][2]} is shared by {len(uses)} sectors")
        result.linedefs.append(line)
    return result


def _two_sided(layout: Layout, uses, vertex, sidedef, window_blocks: bool) -> Linedef:
    """The line between two sectors, front side on the room (see the module docstring)."""
    (i, a, b), (j, c, d) = sorted(uses, key=lambda use: layout.sectors[use[0]].kind != "room")
    if (c, d) != (b, a):
        raise ValueError(f"{layout.id}: sectors {layout.sectors[i].name} and {layout.sectors[j].name} walk "
                         f"their shared edge {a}-{b} the same way (an outline is not clockwise or they overlap)")
    front, back = layout.sectors[i], layout.sectors[j]
    kinds = (front.kind, back.kind)
    if kinds == ("room", "door"):
        line = Linedef(vertex(a), vertex(b), sidedef(i, texturetop=DOOR_TEXTURE), sidedef(j))
        line.fields.update(special=DOOR_OPEN, arg0=0, arg1=DOOR_SPEED, playeruse=True, repeatspecial=True)
    elif kinds == ("room", "window"):
        frame = back.wall_texture
        line = Linedef(vertex(a), vertex(b), sidedef(i, texturetop=frame, texturebottom=frame), sidedef(j))
        if window_blocks:
            line.fields.update(blocking=True, blocksight=True, blockprojectiles=True)
    elif kinds == ("room", "room"):
        line = Linedef(vertex(a), vertex(b), sidedef(i), sidedef(j))
    else:
        raise ValueError(f"{layout.id}: a {kinds[0]} may not touch a {kinds[1]} ({front.name} | {back.name})")
    line.fields["twosided"] = True
    return line


def _wall_texture(layout: Layout, sector: int, a: Point, b: Point) -> str:
    feature = feature_on(layout, a, b)
    return feature.texture if feature else layout.sectors[sector].wall_texture


def _add_exit(layout: Layout, a: Point, b: Point, line: Linedef) -> None:
    feature = feature_on(layout, a, b)
    if feature is not None and feature.exit:
        line.fields.update(special=EXIT_NORMAL, arg0=0, playeruse=True)


def feature_on(layout: Layout, a: Point, b: Point) -> FeatureWall | None:
    """The feature wall that contains the piece a-b, if any."""
    for feature in layout.features:
        s, e = feature.start, feature.end
        if all(p in (s, e) or _strictly_between(p, s, e) for p in (a, b)):
            return feature
    return None


def _things(layout: Layout, side: int) -> list[dict[str, Any]]:
    flags = {flag: True for flag in THING_FLAGS}
    start, monster = layout.start, layout.monsters[side]
    return [
        {"x": float(start.x), "y": float(start.y), "angle": int(start.angle), "type": PLAYER_START, **flags},
        {"x": float(monster.x), "y": float(monster.y), "angle": int(monster.angle), "type": CYBERDEMON, **flags},
    ]


def _param(p: Point, a: Point, b: Point) -> float:
    dx, dy = b[0] - a[0], b[1] - a[1]
    return ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / (dx * dx + dy * dy)


def _strictly_between(p: Point, a: Point, b: Point) -> bool:
    """p lies on the open segment a-b (exact: all coordinates are integers)."""
    cross = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
    return cross == 0 and 0 < _param(p, a, b) < 1


# -- text -----------------------------------------------------------------------------------------------

def textmap(udmf: UdmfMap) -> str:
    """The TEXTMAP lump: ``namespace = "zdoom";`` then things, vertices, linedefs, sidedefs, sectors."""
    blocks = ['namespace = "zdoom";']
    blocks += [_block("thing", i, thing) for i, thing in enumerate(udmf.things)]
    blocks += [_block("vertex", i, {"x": float(x), "y": float(y)}) for i, (x, y) in enumerate(udmf.vertices)]
    for i, line in enumerate(udmf.linedefs):
        fields: dict[str, Any] = {"v1": line.v1, "v2": line.v2, "sidefront": line.front}
        if line.back is not None:
            fields["sideback"] = line.back
        blocks.append(_block("linedef", i, {**fields, **line.fields}))
    blocks += [_block("sidedef", i, {"sector": s.sector, **s.textures}) for i, s in enumerate(udmf.sidedefs)]
    blocks += [_block("sector", i, _sector_fields(s)) for i, s in enumerate(udmf.sectors)]
    return "\n\n".join(blocks) + "\n"


def _sector_fields(sector: Sector) -> dict[str, Any]:
    return {
        "heightfloor": sector.floor,
        "heightceiling": sector.ceiling,
        "texturefloor": sector.floor_texture,
        "textureceiling": sector.ceiling_texture,
        "lightlevel": sector.light,
    }


def _block(kind: str, index: int, fields: dict[str, Any]) -> str:
    body = "\n".join(f"{key} = {_value(value)};" for key, value in fields.items())
    return f"{kind} // {index}\n{{\n{body}\n}}"


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.3f}"
    if isinstance(value, str):
        return f'"{value}"'
    return str(value)
