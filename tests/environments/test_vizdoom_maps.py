"""The Monster Room map builder: WAD lump layout, UDMF text, line orientation, shared-edge splitting,
and that every texture and flat the maps name exists in freedoom2 (the IWAD ViZDoom loads)."""

import re
from pathlib import Path

import pytest

from environments.vizdoom.geometry import Layout, Sector, point_in_outline, signed_area
from environments.vizdoom.layouts import LAYOUTS
from environments.vizdoom.udmf import DOOR_OPEN, EXIT_NORMAL, build_map, split_edges, textmap
from environments.vizdoom.wad import DECORATE, MAP_NAMES, cache_dir, pack_wad, unpack_wad, wad_bytes, wad_path

LAYOUT_IDS = list(LAYOUTS)


def _midpoint_offsets(udmf, line, distance=1.0):
    """Points just right (front) and left (back) of a linedef's midpoint, walking v1 -> v2."""
    (x1, y1), (x2, y2) = udmf.vertices[line.v1], udmf.vertices[line.v2]
    length = ((x2 - x1) ** 2 + (y2 - y1) ** 2) ** 0.5
    nx, ny = (y2 - y1) / length, -(x2 - x1) / length  # right-hand normal (y up)
    mx, my = (x1 + x2) / 2, (y1 + y2) / 2
    return (mx + distance * nx, my + distance * ny), (mx - distance * nx, my - distance * ny)


def test_pack_and_unpack_round_trip_and_header():
    lumps = [("DECORATE", b"abc"), ("MAP01", b""), ("TEXTMAP", b"namespace"), ("ENDMAP", b"")]
    wad = pack_wad(lumps)
    assert wad[:4] == b"PWAD" and int.from_bytes(wad[4:8], "little") == 4
    assert unpack_wad(wad) == lumps
    with pytest.raises(ValueError):
        unpack_wad(b"JUNK" + wad[4:])


@pytest.mark.parametrize("layout_id", LAYOUT_IDS)
def test_wad_lumps_marker_textmap_endmap_per_side(layout_id):
    lumps = unpack_wad(wad_bytes(layout_id))
    names = [name for name, _ in lumps]
    assert names == ["DECORATE", "MAP01", "TEXTMAP", "ENDMAP", "MAP02", "TEXTMAP", "ENDMAP"]
    assert [len(data) for name, data in lumps if name in (*MAP_NAMES, "ENDMAP")] == [0, 0, 0, 0]
    assert lumps[0][1].decode() == DECORATE and "Damage 1000" in DECORATE and "replaces Rocket" in DECORATE
    first, second = (data.decode() for name, data in lumps if name == "TEXTMAP")
    assert first.startswith('namespace = "zdoom";') and second.startswith('namespace = "zdoom";')
    assert first != second  # the monster moved
    layout = LAYOUTS[layout_id]
    for text, monster in zip((first, second), layout.monsters):
        things = re.findall(r"thing // \d+\n\{\n(.*?)\n\}", text, re.S)
        fields = [dict(line.rstrip(";").split(" = ") for line in body.split("\n")) for body in things]
        assert [f["type"] for f in fields] == ["1", "16"]  # player start, Cyberdemon
        assert (float(fields[1]["x"]), float(fields[1]["y"])) == monster.position
        for f in fields:  # zdoom spawns a thing only with single and the skill's flag
            assert all(f[flag] == "true" for flag in ("skill1", "skill5", "single", "coop", "dm"))


@pytest.mark.parametrize("layout_id", LAYOUT_IDS)
@pytest.mark.parametrize("side", [0, 1])
def test_every_line_has_its_front_sector_on_the_right(layout_id, side):
    layout = LAYOUTS[layout_id]
    udmf = build_map(layout, side)
    for line in udmf.linedefs:
        right, left = _midpoint_offsets(udmf, line)
        front = udmf.sectors[udmf.sidedefs[line.front].sector]
        assert point_in_outline(right, front.outline), (front.name, udmf.vertices[line.v1], udmf.vertices[line.v2])
        if line.back is None:
            assert not any(point_in_outline(left, s.outline) for s in layout.sectors)  # void behind a wall
        else:
            back = udmf.sectors[udmf.sidedefs[line.back].sector]
            assert point_in_outline(left, back.outline)
            assert front.kind == "room"  # doors open from the room side; windows frame the room side


@pytest.mark.parametrize("layout_id", LAYOUT_IDS)
def test_shared_edges_are_split_into_single_two_sided_lines(layout_id):
    layout = LAYOUTS[layout_id]
    udmf = build_map(layout, 0)
    vertices = udmf.vertices
    keys = [frozenset((vertices[line.v1], vertices[line.v2])) for line in udmf.linedefs]
    assert len(keys) == len(set(keys))  # no edge is drawn twice
    for line in udmf.linedefs:  # no map vertex lies inside a line: every edge was split
        a, b = vertices[line.v1], vertices[line.v2]
        for p in vertices:
            if p in (a, b):
                continue
            cross = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
            dot = (p[0] - a[0]) * (b[0] - a[0]) + (p[1] - a[1]) * (b[1] - a[1])
            assert not (cross == 0 and 0 < dot < (b[0] - a[0]) ** 2 + (b[1] - a[1]) ** 2), (a, b, p)
    two_sided = [line for line in udmf.linedefs if line.back is not None]
    assert all(line.fields.get("twosided") for line in two_sided)
    assert all(line.back is None for line in udmf.linedefs if not line.fields.get("twosided"))
    # Every shared piece appears once per sector in split_edges and once as a two-sided line.
    shared = [uses for uses in split_edges(layout).values() if len(uses) == 2]
    assert len(shared) == len(two_sided)


@pytest.mark.parametrize("layout_id", LAYOUT_IDS)
def test_doors_windows_and_exits_carry_their_specials_and_flags(layout_id):
    layout = LAYOUTS[layout_id]
    udmf = build_map(layout, 0)
    kinds = {}
    for line in udmf.linedefs:
        back = None if line.back is None else udmf.sectors[udmf.sidedefs[line.back].sector].kind
        kinds.setdefault(back, []).append(line)
    doors = [s for s in layout.sectors if s.kind == "door"]
    windows = [s for s in layout.sectors if s.kind == "window"]
    assert len(kinds["door"]) == 2 * len(doors)  # each door sector has two faces
    for line in kinds["door"]:
        assert line.fields["special"] == DOOR_OPEN and line.fields["arg0"] == 0 and line.fields["arg1"] == 16
        assert line.fields["playeruse"] and line.fields["repeatspecial"] and "monsteruse" not in line.fields
    assert len(kinds["window"]) == 2 * len(windows)
    for line in kinds["window"]:
        assert line.fields["blocking"] and line.fields["blocksight"] and line.fields["blockprojectiles"]
    exits = [line for line in udmf.linedefs if line.fields.get("special") == EXIT_NORMAL]
    assert len(exits) == 2 and all(line.back is None and line.fields["playeruse"] for line in exits)
    open_windows = build_map(layout, 0, window_blocks=False)
    assert not any(line.fields.get("blocksight") for line in open_windows.linedefs)


def test_validate_rejects_counter_clockwise_outlines_and_overlaps():
    square = ((0, 64), (64, 64), (64, 0), (0, 0))
    good = LAYOUTS["monster_room_1"]
    assert signed_area(square) < 0
    ccw = Layout("bad", (Sector("ccw", tuple(reversed(square))),), (), good.start, good.monsters, good.waypoints)
    with pytest.raises(ValueError, match="not clockwise"):
        ccw.validate()
    twins = Layout("bad", (Sector("a", square), Sector("b", square)), (), good.start, good.monsters, good.waypoints)
    with pytest.raises(ValueError, match="same way"):
        build_map(twins, 0)


def test_textmap_fields():
    text = textmap(build_map(LAYOUTS["monster_room_2"], 1))
    assert text.count("sector // ") == len(LAYOUTS["monster_room_2"].sectors)
    assert 'texturemiddle = "SW1BRIK";' in text and "special = 243;" in text and "special = 12;" in text
    assert "blocksight = true;" in text and "heightceiling = 128;" in text


def _freedoom2_names():
    import vizdoom

    lumps = unpack_wad((Path(vizdoom.__file__).parent / "freedoom2.wad").read_bytes())
    names = [name for name, _ in lumps]
    flats = set(names[names.index("F_START"):names.index("F_END")])
    textures = set()
    for name, data in lumps:
        if name in ("TEXTURE1", "TEXTURE2"):
            count = int.from_bytes(data[:4], "little")
            for k in range(count):
                offset = int.from_bytes(data[4 + 4 * k:8 + 4 * k], "little")
                textures.add(data[offset:offset + 8].rstrip(b"\0").decode())
    return textures, flats


def test_every_texture_and_flat_exists_in_freedoom2():
    textures, flats = _freedoom2_names()
    for layout_id in LAYOUT_IDS:
        text = textmap(build_map(LAYOUTS[layout_id], 0))
        used_textures = set(re.findall(r'texture(?:top|middle|bottom) = "([^"]+)"', text))
        used_flats = set(re.findall(r'texture(?:floor|ceiling) = "([^"]+)"', text))
        assert used_textures and used_textures <= textures, used_textures - textures
        assert used_flats and used_flats <= flats, used_flats - flats


def test_wad_is_cached_by_content_hash(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    path = wad_path("monster_room_1")
    assert path.parent == cache_dir() == tmp_path / "igx" / "vizdoom"
    assert path.read_bytes() == wad_bytes("monster_room_1")
    mtime = path.stat().st_mtime_ns
    assert wad_path("monster_room_1") == path and path.stat().st_mtime_ns == mtime  # not rewritten
    assert wad_path("monster_room_1", window_blocks=False) != path
