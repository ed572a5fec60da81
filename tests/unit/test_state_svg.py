"""Each domain's picture (``ServerDomain.picture``): well-formed SVG, one element per cell, and
the cells show the state."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest
from pydantic import TypeAdapter

from hint_server.domains import SERVER_DOMAINS
from hint_server.domains.dond import draw as dond_svg
from hint_server.domains.minigrid import draw as minigrid_svg
from hint_server.domains.tictactoe import draw as tictactoe_svg
from hintrl_schemas import DOMAINS, HintRequest
from hintrl_schemas.domains.dond import DondState
from hintrl_schemas.domains.minigrid import MinigridState
from hintrl_schemas.domains.tictactoe import TicTacToeState

NS = {"svg": "http://www.w3.org/2000/svg"}


def parse(svg: str) -> ET.Element:
    root = ET.fromstring(svg)  # raises on anything that is not well-formed XML
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    return root


def cells(root: ET.Element) -> dict[tuple[int, int], ET.Element]:
    found = root.findall(".//svg:g[@class='cell']", NS)
    by_position = {(int(c.attrib["data-x"]), int(c.attrib["data-y"])): c for c in found}
    assert len(by_position) == len(found), "two cells at one position"
    return by_position


def minigrid_state(**cells_at: list[int]) -> MinigridState:
    """A 7×7 room seen facing north (grey walls around, a red ball at (2, 4)), with cells
    replaced by name: ``c_x_y=[object, colour, state]``."""
    wall, floor = [2, 5, 0], [1, 0, 0]
    image = [[wall if x in (0, 6) or y == 0 else floor for y in range(7)] for x in range(7)]
    image[2][4] = [6, 0, 0]
    for name, cell in cells_at.items():
        _, x, y = name.split("_")
        image[int(x)][int(y)] = cell
    return MinigridState.model_validate({"image": image, "direction": 3})


@pytest.mark.parametrize("name", sorted(DOMAINS))
def test_every_domain_that_draws_pictures_its_example_request(name: str) -> None:
    domain = SERVER_DOMAINS[name]
    picture = domain.picture(TypeAdapter(HintRequest).validate_python(DOMAINS[name].example))
    assert (picture is not None) == domain.draws_pictures()
    if picture is not None:
        assert parse(picture).findall(".//svg:g[@class='cell']", NS)


def test_the_shipped_domains_draw_pictures() -> None:
    assert all(SERVER_DOMAINS[name].draws_pictures() for name in ("minigrid", "tictactoe", "dond"))


@pytest.mark.parametrize("size", [3, 7, 9])
def test_minigrid_draws_one_cell_per_view_position(size: int) -> None:
    image = [[[1, 0, 0] for _ in range(size)] for _ in range(size)]
    root = parse(minigrid_svg(MinigridState.model_validate({"image": image, "direction": 0})))
    assert set(cells(root)) == {(x, y) for x in range(size) for y in range(size)}


def test_minigrid_cells_show_objects_colours_and_the_wall() -> None:
    drawn = cells(parse(minigrid_svg(minigrid_state())))
    ball = drawn[(2, 4)]
    assert (ball.attrib["data-object"], ball.attrib["data-color"]) == ("ball", "red")
    circle = ball.find("svg:circle", NS)
    assert circle is not None
    assert circle.attrib["fill"] == "#ff0000"
    wall = drawn[(0, 3)]
    assert wall.attrib["data-object"] == "wall"

    def ground(cell: ET.Element) -> str:
        rect = cell.find("svg:rect[@class='ground']", NS)
        assert rect is not None
        return rect.attrib["fill"]

    assert ground(wall) != ground(drawn[(1, 3)])  # a wall is not drawn as floor
    assert ball.findtext("svg:title", namespaces=NS) == "(2, 4): red ball"


def test_minigrid_doors_are_drawn_by_state() -> None:
    root = parse(minigrid_svg(minigrid_state(c_1_1=[4, 1, 0], c_3_1=[4, 2, 1], c_5_1=[4, 4, 2])))
    drawn = cells(root)
    by_state = {}
    for x, state in ((1, "open"), (3, "closed"), (5, "locked")):
        assert drawn[(x, 1)].attrib["data-door"] == state
        door = drawn[(x, 1)].find(f"svg:rect[@class='object door-{state}']", NS)
        assert door is not None, state
        by_state[state] = door.attrib["fill"]
    assert by_state["open"] == "none"  # only the frame
    assert (by_state["closed"], by_state["locked"]) == ("#0000ff", "#ffff00")  # filled, by colour
    locked = drawn[(5, 1)]
    assert locked.find("svg:path", NS) is not None  # the keyhole
    assert drawn[(3, 1)].find("svg:path", NS) is None


def test_minigrid_agent_is_an_upward_arrow_at_the_bottom_middle() -> None:
    root = parse(minigrid_svg(minigrid_state()))
    arrows = root.findall(".//svg:polygon[@class='agent']", NS)
    assert len(arrows) == 1
    agent = cells(root)[(3, 6)]
    assert agent.attrib.get("data-agent") == "true"
    assert agent.find("svg:polygon[@class='agent']", NS) is not None
    points = [tuple(map(float, p.split(","))) for p in arrows[0].attrib["points"].split()]
    tip = min(points, key=lambda p: p[1])
    assert tip == points[0]  # the first point is the tip, highest on screen: facing up
    assert tip[0] == pytest.approx(3.5 * 36)  # centred in column 3


def test_minigrid_shows_what_the_agent_carries() -> None:
    root = parse(minigrid_svg(minigrid_state(c_3_6=[5, 4, 0])))  # a yellow key
    agent = cells(root)[(3, 6)]
    assert agent.find("svg:g[@class='carried']", NS) is not None
    assert "carrying yellow key" in (agent.findtext("svg:title", namespaces=NS) or "")
    assert root.findtext("svg:text[@class='caption']", namespaces=NS) == (
        "facing north · carrying yellow key"
    )
    empty_handed = parse(minigrid_svg(minigrid_state()))
    assert cells(empty_handed)[(3, 6)].find("svg:g[@class='carried']", NS) is None


def test_minigrid_draws_a_full_grid_whole_north_up_the_arrow_pointing_its_way() -> None:
    # A 9×6 room (--hint-view full's state), the agent at (2, 3) facing east.
    wall, floor = [2, 5, 0], [1, 0, 0]
    image = [[wall if x in (0, 8) or y in (0, 5) else floor for y in range(6)] for x in range(9)]
    image[2][3] = [10, 0, 0]
    image[6][3] = [6, 0, 0]
    root = parse(minigrid_svg(MinigridState.model_validate({"image": image, "direction": 0})))
    drawn = cells(root)
    assert set(drawn) == {(x, y) for x in range(9) for y in range(6)}
    assert drawn[(2, 3)].attrib.get("data-agent") == "true"
    assert drawn[(6, 3)].attrib["data-object"] == "ball"
    arrow = root.find(".//svg:polygon[@class='agent']", NS)
    assert arrow is not None
    assert arrow.attrib["transform"] == f"rotate(90 {2.5 * 36:g} {3.5 * 36:g})"  # east
    assert root.findtext("svg:text[@class='caption']", namespaces=NS) == (
        "facing east · carrying not shown"
    )


def tictactoe(board: str, to_move: str = "X") -> TicTacToeState:
    """A board written row by row, ``.`` for an empty cell: ``"XO..X...."``."""
    marks = ["" if c == "." else c for c in board]
    legal = [k for k, m in enumerate(marks) if not m]
    return TicTacToeState.model_validate({"board": marks, "to_move": to_move, "legal": legal})


def test_tictactoe_draws_nine_cells_numbered_as_the_actions() -> None:
    root = parse(tictactoe_svg(tictactoe("XO..XO...")))
    drawn = root.findall(".//svg:g[@class='cell']", NS)
    assert len(drawn) == 9
    for cell in drawn:
        k = int(cell.attrib["data-cell"])
        # Row r holds cells 3r..3r+2: cell k is in row k // 3, column k % 3.
        assert (int(cell.attrib["data-y"]), int(cell.attrib["data-x"])) == divmod(k, 3)
        assert cell.findtext("svg:text[@class='number']", namespaces=NS) == str(k)
        ground = cell.find("svg:rect[@class='ground']", NS)
        assert ground is not None
        assert (float(ground.attrib["x"]), float(ground.attrib["y"])) == (
            (k % 3) * 72,
            (k // 3) * 72,
        )


def test_tictactoe_marks_and_legal_moves_are_drawn_where_the_board_has_them() -> None:
    drawn = cells(parse(tictactoe_svg(tictactoe("XO..XO...", "X"))))
    by_cell = {int(c.attrib["data-cell"]): c for c in drawn.values()}
    for k, expected in enumerate("XO..XO..."):
        cell = by_cell[k]
        x_marks = cell.findall("svg:path[@class='mark mark-x']", NS)
        o_marks = cell.findall("svg:circle[@class='mark mark-o']", NS)
        assert (len(x_marks), len(o_marks)) == (expected == "X", expected == "O"), k
        assert cell.attrib["data-legal"] == ("true" if expected == "." else "false"), k
    assert (
        by_cell[7].findtext("svg:title", namespaces=NS) == "cell 7 (row 2, column 1): empty, legal"
    )
    root = parse(tictactoe_svg(tictactoe("X........", "O")))
    assert root.findtext("svg:text[@class='caption']", namespaces=NS) == (
        "O to move · legal: 1, 2, 3, 4, 5, 6, 7, 8"
    )


def dond(**changes: object) -> DondState:
    state = {
        "counts": [1, 2, 3],
        "my_values": [4, 0, 2],
        "partner_last_act": "PROPOSE",
        "partner_offer": [1, 1, 1],
        "turns_remaining": 9,
    }
    return DondState.model_validate({**state, **changes})


def test_dond_draws_one_row_per_item_with_its_count_value_and_offer() -> None:
    root = parse(dond_svg(dond(my_last_offer=[1, 0, 3])))
    rows = root.findall(".//svg:g[@class='cell']", NS)
    assert [r.attrib["data-item"] for r in rows] == ["book", "hat", "ball"]
    for row, count, value, offered, asked in zip(
        rows, [1, 2, 3], [4, 0, 2], [1, 1, 1], [1, 0, 3], strict=True
    ):
        assert (row.attrib["data-count"], row.attrib["data-value"]) == (str(count), str(value))
        assert row.attrib["data-asked"] == str(asked)
        assert len(row.findall("svg:rect[@class='token']", NS)) == count - offered
        assert len(row.findall("svg:rect[@class='token offered']", NS)) == offered
    assert root.findtext("svg:text[@class='caption']", namespaces=NS) == (
        "partner: PROPOSE · its offer is worth 6 of 10 to me · 9 turns left"
    )


def test_dond_before_any_offer_fills_no_token() -> None:
    root = parse(dond_svg(dond(partner_last_act=None, partner_offer=None)))
    rows = root.findall(".//svg:g[@class='cell']", NS)
    assert len(rows) == 3
    assert not root.findall(".//svg:rect[@class='token offered']", NS)
    assert len(root.findall(".//svg:rect[@class='token']", NS)) == 1 + 2 + 3
    assert all("data-offered" not in r.attrib for r in rows)
    assert root.findtext("svg:text[@class='caption']", namespaces=NS) == (
        "partner: not moved yet · 9 turns left"
    )
