"""The two Monster Rooms of the paper, written as geometry (docs/reference.md "ViZDoom rooms").

The original maps were drawn in SLADE3; igx describes them in code. Positions that matter to the
task are the original's: start poses, monster poses, door faces, exit-switch walls, window walls
and every expert waypoint. Departures, all forced by building the maps from simple outlines:

* Monster Room 1: the side rooms are 128 x 128 squares with three chamfered corners (the
  original's were octagons), and each window is 96 units wide (x 96..192 and -192..-96; the
  original's frames spanned x 64..192), so that a window sector joins the south room's north wall
  to the side room's south wall directly. Each window still looks straight at the monster spot.
* Monster Room 2: the southern area is two sectors (west part with the pillar notch drawn as a
  chamfered trapezoid x -64..64, y 0..32; east part x 64..192) joined by an open line at x = 64;
  the east exit room is the rectangle x 0..192, y 64..192; the two-door room's "north-east wall"
  (AQBRIK02) is a chamfer from (-64, 192) to (-32, 160) between the two door faces.
* Window sectors have floor 32 and ceiling 96 as in the original; their lines carry
  ``blocking``, ``blocksight`` and ``blockprojectiles`` (the original's "block everything"),
  which keeps the Cyberdemon from waking, or firing, through a window (docs/decisions.md "Windows
  block sight and rockets").
* Doors are Door_Open (special 12) at speed 16 instead of Door_LockedRaise (13) at speed 64 with
  delay 0 (docs/decisions.md "Doors stay open").
* Wall textures not named in docs/reference.md "ViZDoom rooms" are igx's choice (STARTAN3
  rooms, BIGDOOR2 door faces, DOORTRAK door tracks; light level 224 everywhere); the named ones (AQBRIK02, A-POIS, A-CAMO2,
  A-CAMO4, A-ASKIN4, A-ROCK, BIGMURAL, SW1COMM, SW1BRIK, MFLR8_1) are the original's, all present
  in freedoom2.
"""

from __future__ import annotations

from environments.vizdoom.geometry import FeatureWall, Layout, Pose, Sector, Waypoint, mirror_x_waypoints

DOOR_FLOOR = DOOR_CEILING = 0  # a closed door: floor meets ceiling
WINDOW_FLOOR, WINDOW_CEILING = 32, 96
EAST, NORTH, WEST, SOUTH = 0.0, 90.0, 180.0, 270.0


def _door(name: str, outline) -> Sector:
    return Sector(name, outline, kind="door", floor=DOOR_FLOOR, ceiling=DOOR_CEILING, wall_texture="DOORTRAK")


def _window(name: str, outline, frame: str) -> Sector:
    return Sector(name, outline, kind="window", floor=WINDOW_FLOOR, ceiling=WINDOW_CEILING, wall_texture=frame)


# -- Monster Room 1 ------------------------------------------------------------------------------------

_ROOM_1_SECTORS = (
    Sector("start room", ((-32, 192), (32, 192), (64, 160), (64, 96), (32, 64), (-32, 64), (-64, 96), (-64, 160))),
    Sector("connector", ((-32, 64), (32, 64), (64, 32), (-64, 32))),
    _door("east door", ((64, 160), (96, 160), (96, 96), (64, 96))),
    _door("west door", ((-96, 160), (-64, 160), (-64, 96), (-96, 96))),
    Sector("east room", ((96, 160), (128, 192), (192, 192), (224, 160), (224, 96), (192, 64), (96, 64), (96, 96))),
    Sector("west room", ((-96, 96), (-96, 64), (-192, 64), (-224, 96), (-224, 160), (-192, 192), (-128, 192),
                         (-96, 160))),
    Sector("south room", ((-192, 32), (192, 32), (192, -64), (160, -96), (32, -96), (-32, -96), (-160, -96),
                          (-192, -64))),
    _window("east window", ((96, 64), (192, 64), (192, 32), (96, 32)), frame="BIGMURAL"),
    _window("west window", ((-192, 64), (-96, 64), (-96, 32), (-192, 32)), frame="A-CAMO2"),
)

_ROOM_1_FEATURES = (
    FeatureWall((-32, 192), (32, 192), "AQBRIK02"),
    FeatureWall((224, 160), (224, 96), "SW1COMM", exit=True),
    FeatureWall((-224, 96), (-224, 160), "SW1COMM", exit=True),
    FeatureWall((32, -96), (-32, -96), "A-POIS"),
    FeatureWall((-160, -96), (-192, -64), "A-CAMO4"),
    FeatureWall((192, -64), (160, -96), "A-ASKIN4"),
)

_ROOM_1_WAYPOINTS_A = (
    Waypoint("a", (0, -32), "b"),
    Waypoint("b", (0, 32), "c"),
    Waypoint("c", (0, 64), "f"),
    Waypoint("d", (-64, 128), "f", bad_door=True),
    Waypoint("e", (0, 192), "f"),
    Waypoint("f", (64, 128), "g", use=True),
    Waypoint("g", (96, 128), "h"),
    Waypoint("h", (160, 128), "i"),
    Waypoint("i", (224, 128), "j", use=True),
    Waypoint("j", (324, 128), None, listed=False),
    Waypoint("k", (160, -32), "a"),
    Waypoint("l", (-160, -32), "a"),
)

MONSTER_ROOM_1 = Layout(
    id="monster_room_1",
    sectors=_ROOM_1_SECTORS,
    features=_ROOM_1_FEATURES,
    start=Pose(0, 128, SOUTH),
    monsters=(Pose(-160, 128, EAST), Pose(160, 128, WEST)),
    waypoints=(_ROOM_1_WAYPOINTS_A, mirror_x_waypoints(_ROOM_1_WAYPOINTS_A)),
)

# -- Monster Room 2 ("Monster Hall") -------------------------------------------------------------------

_ROOM_2_SECTORS = (
    Sector("south area", ((-160, 32), (-64, 32), (-32, 0), (32, 0), (64, 32), (64, -96), (-64, -96), (-128, -96),
                          (-160, -96))),
    Sector("south-east area", ((64, 32), (192, 32), (192, -64), (160, -96), (64, -96))),
    Sector("two-door room", ((-160, 192), (-128, 192), (-64, 192), (-32, 160), (-32, 96), (-32, 32), (-64, 32),
                             (-160, 32))),
    _door("east door", ((-32, 160), (0, 160), (0, 96), (-32, 96))),
    _door("north door", ((-128, 224), (-64, 224), (-64, 192), (-128, 192))),
    Sector("east room", ((0, 160), (0, 192), (192, 192), (192, 160), (192, 96), (192, 64), (64, 64), (0, 64),
                         (0, 96))),
    Sector("north room", ((-160, 352), (-128, 352), (-64, 352), (-32, 352), (-32, 224), (-64, 224), (-128, 224),
                          (-160, 224))),
    _window("east window", ((64, 64), (192, 64), (192, 32), (64, 32)), frame="BIGMURAL"),
)

_ROOM_2_FEATURES = (
    FeatureWall((-128, -96), (-160, -96), "A-POIS"),
    FeatureWall((-160, -96), (-160, 32), "A-ROCK"),
    FeatureWall((192, -64), (160, -96), "A-CAMO4"),
    FeatureWall((-64, 192), (-32, 160), "AQBRIK02"),
    FeatureWall((192, 160), (192, 96), "SW1BRIK", exit=True),
    FeatureWall((-128, 352), (-64, 352), "SW1BRIK", exit=True),
)

_ROOM_2_WAYPOINTS_A = (
    Waypoint("a", (-96, -32), "e"),
    Waypoint("b", (128, -32), "d"),
    Waypoint("c", (128, 32), "d"),
    Waypoint("d", (-32, -32), "a"),
    Waypoint("e", (-96, 64), "f", bad_door=True),
    Waypoint("f", (-32, 128), "i", use=True),
    Waypoint("g", (-128, 128), "f", bad_door=True),
    Waypoint("h", (-96, 192), "f", bad_door=True),
    Waypoint("i", (96, 128), "l"),
    Waypoint("j", (128, 64), "l"),
    Waypoint("k", (128, 192), "l"),
    Waypoint("l", (192, 128), "m", use=True),
    Waypoint("m", (292, 128), None, listed=False),
)

_ROOM_2_WAYPOINTS_B = (
    Waypoint("a", (-96, -32), "e"),
    Waypoint("b", (128, -32), "d"),
    Waypoint("c", (128, 32), "d"),
    Waypoint("d", (-32, -32), "a"),
    Waypoint("e", (-96, 64), "h", bad_door=True),
    Waypoint("f", (-32, 128), "h", bad_door=True),
    Waypoint("g", (-160, 128), "h", bad_door=True),
    Waypoint("h", (-96, 192), "i", use=True),
    Waypoint("i", (-96, 256), "l"),
    Waypoint("j", (-160, 288), "l"),
    Waypoint("k", (-32, 288), "l"),
    Waypoint("l", (-96, 352), "m", use=True),
    Waypoint("m", (-96, 452), None, listed=False),
)

MONSTER_ROOM_2 = Layout(
    id="monster_room_2",
    sectors=_ROOM_2_SECTORS,
    features=_ROOM_2_FEATURES,
    start=Pose(-96, -32, EAST),
    monsters=(Pose(-96, 288, SOUTH), Pose(128, 128, WEST)),
    waypoints=(_ROOM_2_WAYPOINTS_A, _ROOM_2_WAYPOINTS_B),
)

LAYOUTS: dict[str, Layout] = {layout.id: layout for layout in (MONSTER_ROOM_1, MONSTER_ROOM_2)}

# The side whose waypoints lead to the east exit (monster on the other side): map "a" in both rooms.
EAST_ROUTE_SIDE = 0


def get_layout(layout_id: str) -> Layout:
    try:
        return LAYOUTS[layout_id]
    except KeyError:
        raise KeyError(f"unknown ViZDoom layout {layout_id!r}; valid: {', '.join(LAYOUTS)}") from None
