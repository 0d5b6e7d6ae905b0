"""The eight maps equal, character for character, the code-verified maps of docs/reference.md "Minigrid maps"."""

import pytest

from environments.minigrid.maps import GYM_IDS, MAPS, get_map

# The maps of docs/reference.md "Minigrid maps", in the original's printout (its x header only for
# Single Branch; expected_text adds it to the others).
SPEC_ASCII = {
    "single_branch": """
   x 0123456
y0   #######
y1   #..##R#
y2   #gggO.#
y3   #@....#
y4   #gggO.#
y5   #..##B#
y6   #######""",
    "backtrack_1": """
y0   #######
y1   #....R#
y2   #.ggOg#
y3   #@yyyy#
y4   #.ppOp#
y5   #....B#
y6   #######""",
    "backtrack_2": """
y0   #########
y1   #......R#
y2   #.gppOpp#
y3   #.g.ppp.#
y4   #@g.....#
y5   #.g.yyy.#
y6   #.gyyOyy#
y7   #......B#
y8   #########""",
    "early_explore_1": """
y0   #######
y1   #.B...#
y2   #.gggg#
y3   #@..R.#
y4   #.pppp#
y5   #..O..#
y6   #######""",
    "early_explore_2": """
y0   #########
y1   #......R#
y2   #.gggggg#
y3   #.pppppp#
y4   #@.....B#
y5   #.yyyyyy#
y6   #.b.....#
y7   #Ob.....#
y8   #########""",
    "early_explore_3": """
y0   #########
y1   #......R#
y2   #.gggggg#
y3   #.pppppp#
y4   #@.....B#
y5   #.yyyyyy#
y6   #.bbbbbb#
y7   #..O....#
y8   #########""",
    "late_explore": """
y0   #########
y1   #ggggO.b#
y2   #ggggg.b#
y3   #......B#
y4   #@yyyyyy#
y5   #......R#
y6   #ppppp.r#
y7   #ppppO.r#
y8   #########""",
    "open": """
y0   #########
y1   #O.....O#
y2   #...g...#
y3   #..@@@..#
y4   #.y@@@p.#
y5   #..@@@..#
y6   #...r...#
y7   #B.....R#
y8   #########""",
}


def expected_text(map_id: str) -> str:
    block = SPEC_ASCII[map_id].strip("\n")
    if block.lstrip().startswith("x"):
        return block
    width = len(block.splitlines()[0]) - len("y0   ")
    return "   x " + "".join(str(x) for x in range(width)) + "\n" + block


def test_map_order_and_ids():
    assert list(MAPS) == ["single_branch", "backtrack_1", "backtrack_2", "early_explore_1",
                          "early_explore_2", "early_explore_3", "late_explore", "open"]
    assert [m.gym_id for m in MAPS.values()] == [
        "igx/SingleBranch-v0", "igx/Backtrack1-v0", "igx/Backtrack2-v0", "igx/EarlyExplore1-v0",
        "igx/EarlyExplore2-v0", "igx/EarlyExplore3-v0", "igx/LateExplore-v0", "igx/Open-v0"]
    assert [m.paper_era_id for m in MAPS.values()] == [
        "ImpossiblyGood-ExampleOne-7x7-v0", "ImpossiblyGood-ExampleTwo-7x7-v0",
        "ImpossiblyGood-ExampleTwo-9x9-v0", "ImpossiblyGood-ExampleThree-7x7-v0",
        "ImpossiblyGood-ExampleThreeEasy-9x9-v0", "ImpossiblyGood-ExampleThreeMed-9x9-v0",
        "ImpossiblyGood-ExampleFour-9x9-v0", "ImpossiblyGood-ExampleFive-9x9-v0"]
    assert [m.readme_id for m in MAPS.values()] == [
        "ImpossiblyGood-SingleBranch-v0", "ImpossiblyGood-Backtrack1-v0", "ImpossiblyGood-Backtrack2-v0",
        "ImpossiblyGood-EarlyExplore1-v0", "ImpossiblyGood-EarlyExplore2-v0",
        "ImpossiblyGood-EarlyExplore3-v0", "ImpossiblyGood-LateExplore-v0", "ImpossiblyGood-Open-v0"]
    assert len(GYM_IDS) == 24
    assert all(get_map(g).id == m for g, m in GYM_IDS.items())


@pytest.mark.parametrize("map_id", list(SPEC_ASCII))
def test_text_equals_spec(map_id):
    assert MAPS[map_id].text() == expected_text(map_id)


@pytest.mark.parametrize("map_id", list(SPEC_ASCII))
def test_max_steps_and_doors(map_id):
    spec = MAPS[map_id]
    assert spec.max_steps == 2 * spec.width * spec.height
    assert spec.max_steps == (98 if spec.width == 7 else 162)
    assert spec.door("red") != spec.door("blue")


def test_code_verified_details():
    assert MAPS["late_explore"].blue_door == (7, 3) and MAPS["late_explore"].red_door == (7, 5)
    assert len(MAPS["open"].start_cells) == 9 and (4, 4) in MAPS["open"].start_cells
    assert all((x, y) != (4, 4) for x, y, _ in MAPS["open"].walls)
    with pytest.raises(KeyError):
        get_map("no_such_map")
