"""The eight Minigrid maps of the paper, as plain data.

These are the maps the original code actually instantiated (docs/reference.md "Minigrid maps",
printed from the running environments), not the maps drawn in its docstrings. Two of those
docstrings are wrong and igx follows the code (docs/decisions.md "The maps are the ones the
original code built"):

* Late Explore: the blue door is at (7, 3) and the red door at (7, 5) (the docstring swaps them).
* Open: there is no wall at the centre (4, 4), and the start region is all 9 cells of
  x in {3, 4, 5} x y in {3, 4, 5} (the docstring shows 8).

Coordinates are Minigrid's: x is the column (rightwards), y the row (downwards); the outer ring of
every map is grey wall and is not listed in ``walls``. Every ball takes the episode's goal colour, so
balls carry no colour here. Each map has exactly one red and one blue door, closed and unlocked.

This module imports nothing beyond the standard library, so any package may read the maps.
"""

from __future__ import annotations

from dataclasses import dataclass

Cell = tuple[int, int]
ColoredCell = tuple[int, int, str]  # (x, y, colour name as in minigrid.core.constants.COLOR_NAMES)

GOAL_COLORS = ("red", "blue")  # index drawn at reset: 0 = red goal, 1 = blue goal

# Characters of the text rendering (the legend of docs/reference.md "Minigrid maps").
WALL_CHARS = {"grey": "#", "green": "g", "yellow": "y", "purple": "p", "blue": "b", "red": "r"}
BALL_CHAR, RED_DOOR_CHAR, BLUE_DOOR_CHAR, START_CHAR, FLOOR_CHAR = "O", "R", "B", "@", "."


@dataclass(frozen=True)
class MapSpec:
    """One paper map: its names, its size and every object on it."""

    id: str  # igx id, e.g. "late_explore"
    paper_name: str  # e.g. "Late Explore"
    gym_id: str  # e.g. "igx/LateExplore-v0"
    paper_era_id: str  # the id the paper's experiments used, e.g. "ImpossiblyGood-ExampleFour-9x9-v0"
    readme_id: str  # the original README's friendly id, e.g. "ImpossiblyGood-LateExplore-v0"
    original_class: str  # the original code's class, e.g. "ExampleFour9x9"
    width: int
    height: int
    walls: tuple[ColoredCell, ...]  # interior walls only; the border ring is grey wall
    balls: tuple[Cell, ...]
    red_door: Cell
    blue_door: Cell
    start_cells: tuple[Cell, ...]  # the agent starts on one of these, uniformly; direction uniform

    @property
    def max_steps(self) -> int:
        """The paper's time limit, 2*W*H (98 on 7x7, 162 on 9x9)."""
        return 2 * self.width * self.height

    @property
    def aliases(self) -> tuple[str, ...]:
        """Other gymnasium ids registered for this map (paper-era id first, then the README id)."""
        return (self.paper_era_id, self.readme_id)

    @property
    def size(self) -> str:
        return f"{self.width}x{self.height}"

    def door(self, color: str) -> Cell:
        """The door of ``color`` ("red" or "blue"); the goal door is the one of the goal colour."""
        if color == "red":
            return self.red_door
        if color == "blue":
            return self.blue_door
        raise ValueError(f"maps have only red and blue doors, not {color!r}")

    def char_rows(self) -> list[str]:
        """The map as rows of legend characters, row y = 0 first."""
        rows = [[FLOOR_CHAR] * self.width for _ in range(self.height)]
        for y in range(self.height):
            for x in range(self.width):
                if x in (0, self.width - 1) or y in (0, self.height - 1):
                    rows[y][x] = WALL_CHARS["grey"]
        for x, y, color in self.walls:
            rows[y][x] = WALL_CHARS[color]
        for x, y in self.balls:
            rows[y][x] = BALL_CHAR
        rows[self.red_door[1]][self.red_door[0]] = RED_DOOR_CHAR
        rows[self.blue_door[1]][self.blue_door[0]] = BLUE_DOOR_CHAR
        for x, y in self.start_cells:
            rows[y][x] = START_CHAR
        return ["".join(row) for row in rows]

    def text(self, coordinates: bool = True) -> str:
        """The map as docs/reference.md "Minigrid maps" draws it.

        With ``coordinates`` a header ``   x 0123...`` and a ``y<row>   `` prefix on every row are added,
        as the original's printout of Single Branch has them.
        """
        rows = self.char_rows()
        if not coordinates:
            return "\n".join(rows)
        header = "   x " + "".join(str(x) for x in range(self.width))
        return "\n".join([header] + [f"y{y}   {row}" for y, row in enumerate(rows)])


def _hline(color: str, x0: int, x1: int, y: int) -> tuple[ColoredCell, ...]:
    return tuple((x, y, color) for x in range(x0, x1 + 1))


def _vline(color: str, x: int, y0: int, y1: int) -> tuple[ColoredCell, ...]:
    return tuple((x, y, color) for y in range(y0, y1 + 1))


def _spec(id: str, paper_name: str, gym_name: str, era: str, readme: str, cls: str, size: int,
          walls: tuple[ColoredCell, ...], balls: tuple[Cell, ...], red: Cell, blue: Cell,
          start: tuple[Cell, ...]) -> MapSpec:
    return MapSpec(id=id, paper_name=paper_name, gym_id=f"igx/{gym_name}-v0",
                   paper_era_id=f"ImpossiblyGood-{era}-v0", readme_id=f"ImpossiblyGood-{readme}-v0",
                   original_class=cls, width=size, height=size, walls=walls, balls=balls,
                   red_door=red, blue_door=blue, start_cells=start)


SINGLE_BRANCH = _spec(
    "single_branch", "Single Branch", "SingleBranch", "ExampleOne-7x7", "SingleBranch", "ExampleOne7x7", 7,
    walls=_hline("green", 1, 3, 2) + _hline("green", 1, 3, 4) + _hline("grey", 3, 4, 1) + _hline("grey", 3, 4, 5),
    balls=((4, 2), (4, 4)), red=(5, 1), blue=(5, 5), start=((1, 3),),
)

BACKTRACK_1 = _spec(
    # The original README id ImpossiblyGood-Backtrack1-v0 had a broken entry point; in igx it works.
    "backtrack_1", "Backtrack 1", "Backtrack1", "ExampleTwo-7x7", "Backtrack1", "ExampleTwo7x7", 7,
    walls=_hline("yellow", 2, 5, 3) + _hline("green", 2, 3, 2) + _hline("green", 5, 5, 2)
    + _hline("purple", 2, 3, 4) + _hline("purple", 5, 5, 4),
    balls=((4, 2), (4, 4)), red=(5, 1), blue=(5, 5), start=((1, 3),),
)

BACKTRACK_2 = _spec(
    "backtrack_2", "Backtrack 2", "Backtrack2", "ExampleTwo-9x9", "Backtrack2", "ExampleTwo9x9", 9,
    walls=_vline("green", 2, 2, 6)
    + _hline("purple", 3, 4, 2) + _hline("purple", 6, 7, 2) + _hline("purple", 4, 6, 3)
    + _hline("yellow", 4, 6, 5) + _hline("yellow", 3, 4, 6) + _hline("yellow", 6, 7, 6),
    balls=((5, 2), (5, 6)), red=(7, 1), blue=(7, 7), start=((1, 4),),
)

EARLY_EXPLORE_1 = _spec(
    "early_explore_1", "Early Explore 1", "EarlyExplore1", "ExampleThree-7x7", "EarlyExplore1",
    "ExampleThree7x7", 7,
    walls=_hline("green", 2, 5, 2) + _hline("purple", 2, 5, 4),
    balls=((3, 5),), red=(4, 3), blue=(2, 1), start=((1, 3),),
)

EARLY_EXPLORE_2 = _spec(
    "early_explore_2", "Early Explore 2", "EarlyExplore2", "ExampleThreeEasy-9x9", "EarlyExplore2",
    "ExampleThreeEasy9x9", 9,
    walls=_hline("green", 2, 7, 2) + _hline("purple", 2, 7, 3) + _hline("yellow", 2, 7, 5) + _vline("blue", 2, 6, 7),
    balls=((1, 7),), red=(7, 1), blue=(7, 4), start=((1, 4),),
)

EARLY_EXPLORE_3 = _spec(
    "early_explore_3", "Early Explore 3", "EarlyExplore3", "ExampleThreeMed-9x9", "EarlyExplore3",
    "ExampleThreeMed9x9", 9,
    walls=_hline("green", 2, 7, 2) + _hline("purple", 2, 7, 3) + _hline("yellow", 2, 7, 5) + _hline("blue", 2, 7, 6),
    balls=((3, 7),), red=(7, 1), blue=(7, 4), start=((1, 4),),
)

LATE_EXPLORE = _spec(
    # Doors as the code placed them (blue (7,3), red (7,5)); the original docstring swaps them.
    "late_explore", "Late Explore", "LateExplore", "ExampleFour-9x9", "LateExplore", "ExampleFour9x9", 9,
    walls=_hline("green", 1, 4, 1) + _hline("green", 1, 5, 2) + _hline("yellow", 2, 7, 4)
    + _hline("purple", 1, 4, 7) + _hline("purple", 1, 5, 6) + _vline("blue", 7, 1, 2) + _vline("red", 7, 6, 7),
    balls=((5, 1), (5, 7)), red=(7, 5), blue=(7, 3), start=((1, 4),),
)

OPEN = _spec(
    # As the code built it: no centre wall, 9 start cells (the original docstring shows a wall at (4,4)).
    "open", "Open", "Open", "ExampleFive-9x9", "Open", "ExampleFive9x9", 9,
    walls=((4, 2, "green"), (2, 4, "yellow"), (6, 4, "purple"), (4, 6, "red")),
    balls=((1, 1), (7, 1)), red=(7, 7), blue=(1, 7),
    start=tuple((x, y) for y in (3, 4, 5) for x in (3, 4, 5)),
)

MAPS: dict[str, MapSpec] = {
    spec.id: spec
    for spec in (SINGLE_BRANCH, BACKTRACK_1, BACKTRACK_2, EARLY_EXPLORE_1, EARLY_EXPLORE_2,
                 EARLY_EXPLORE_3, LATE_EXPLORE, OPEN)
}

# Every gymnasium id (canonical and aliases) -> igx map id.
GYM_IDS: dict[str, str] = {
    gym_id: spec.id for spec in MAPS.values() for gym_id in (spec.gym_id, *spec.aliases)
}


def get_map(map_id: str) -> MapSpec:
    """The map of an igx id (``"late_explore"``) or of any of its gymnasium ids."""
    if map_id in MAPS:
        return MAPS[map_id]
    if map_id in GYM_IDS:
        return MAPS[GYM_IDS[map_id]]
    raise KeyError(f"unknown minigrid map {map_id!r}; known: {', '.join(MAPS)}")
