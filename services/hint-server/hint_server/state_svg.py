"""Each domain's state drawn as SVG, for the prompt lab (``/ui``).

One function per domain, taking the domain's validated state model and returning an SVG
document as text. Each is self-contained and imports only from ``hintrl_schemas``, so that
it can move into its domain module unchanged. The documents are built with
``xml.etree.ElementTree``, which escapes every text and attribute: a goal or an object name
cannot inject markup into the page.

Every drawn cell (or item) is one ``<g class="cell">`` element carrying ``data-*`` attributes
that say what it shows, with a ``<title>`` the browser shows as a tooltip.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable, Mapping
from typing import Any

from hintrl_schemas.domains.dond import ITEMS, TOTAL_VALUE, DondState, worth
from hintrl_schemas.domains.minigrid import (
    COLORS,
    DIRECTIONS,
    DOOR_STATES,
    OBJECTS,
    MinigridState,
    agent_cell,
)
from hintrl_schemas.domains.tictactoe import TicTacToeState

SVG_NS = "http://www.w3.org/2000/svg"
ET.register_namespace("", SVG_NS)


def _svg(width: float, height: float, label: str) -> ET.Element:
    root = ET.Element(
        "svg",
        {
            "xmlns": SVG_NS,
            "viewBox": f"0 0 {width:g} {height:g}",
            "width": f"{width:g}",
            "height": f"{height:g}",
            "role": "img",
            "aria-label": label,
        },
    )
    ET.SubElement(root, "title").text = label
    return root


def _to_text(root: ET.Element) -> str:
    return ET.tostring(root, encoding="unicode")


# --- Minigrid ------------------------------------------------------------------------------

# Minigrid's own palette (minigrid.core.constants.COLORS), so the picture matches its renders.
_MINIGRID_RGB = {
    "red": "#ff0000",
    "green": "#00ff00",
    "blue": "#0000ff",
    "purple": "#7027c3",
    "yellow": "#ffff00",
    "grey": "#646464",
}
_MINIGRID_GROUND = {
    "unseen": "#0b0b0b",
    "empty": "#2b2b2b",
    "wall": "#7f7f7f",
    "lava": "#ff8000",
    "goal": "#00b000",
}
_CELL = 36
_CAPTION = 22


def _minigrid_object(
    cell: ET.Element, kind: str, rgb: str, door: str, x0: float, y0: float
) -> None:
    """The object drawn inside the cell whose top-left corner is ``(x0, y0)``."""
    c, s = _CELL / 2, _CELL
    if kind == "ball":
        ET.SubElement(
            cell,
            "circle",
            {
                "cx": f"{x0 + c:g}",
                "cy": f"{y0 + c:g}",
                "r": f"{s * 0.3:g}",
                "fill": rgb,
                "class": "object",
            },
        )
    elif kind == "key":
        ET.SubElement(
            cell,
            "circle",
            {
                "cx": f"{x0 + c:g}",
                "cy": f"{y0 + s * 0.3:g}",
                "r": f"{s * 0.17:g}",
                "fill": "none",
                "stroke": rgb,
                "stroke-width": "3",
                "class": "object",
            },
        )
        ET.SubElement(
            cell,
            "path",
            {
                "d": f"M{x0 + c:g} {y0 + s * 0.47:g} V{y0 + s * 0.85:g} h{s * 0.15:g} "
                f"M{x0 + c:g} {y0 + s * 0.7:g} h{s * 0.12:g}",
                "stroke": rgb,
                "stroke-width": "3",
                "fill": "none",
            },
        )
    elif kind == "box":
        ET.SubElement(
            cell,
            "rect",
            {
                "x": f"{x0 + s * 0.18:g}",
                "y": f"{y0 + s * 0.18:g}",
                "width": f"{s * 0.64:g}",
                "height": f"{s * 0.64:g}",
                "fill": "none",
                "stroke": rgb,
                "stroke-width": "3",
                "class": "object",
            },
        )
        ET.SubElement(
            cell,
            "path",
            {
                "d": f"M{x0 + s * 0.18:g} {y0 + c:g} h{s * 0.64:g}",
                "stroke": rgb,
                "stroke-width": "2",
            },
        )
    elif kind == "door":
        # Open: only the frame; closed: filled; locked: filled with a keyhole.
        fill = "none" if door == "open" else rgb
        ET.SubElement(
            cell,
            "rect",
            {
                "x": f"{x0 + 2:g}",
                "y": f"{y0 + 2:g}",
                "width": f"{s - 4:g}",
                "height": f"{s - 4:g}",
                "fill": fill,
                "fill-opacity": "0.55" if door == "closed" else "1",
                "stroke": rgb,
                "stroke-width": "3",
                "class": f"object door-{door}",
            },
        )
        if door == "closed":
            ET.SubElement(
                cell,
                "circle",
                {"cx": f"{x0 + s * 0.75:g}", "cy": f"{y0 + c:g}", "r": "2.5", "fill": "#000"},
            )
        elif door == "locked":
            ET.SubElement(
                cell,
                "path",
                {
                    "d": f"M{x0 + c:g} {y0 + s * 0.38:g} v{s * 0.3:g}",
                    "stroke": "#000",
                    "stroke-width": "4",
                    "stroke-linecap": "round",
                },
            )
    elif kind == "floor":
        ET.SubElement(
            cell,
            "rect",
            {
                "x": f"{x0 + 1:g}",
                "y": f"{y0 + 1:g}",
                "width": f"{s - 2:g}",
                "height": f"{s - 2:g}",
                "fill": rgb,
                "fill-opacity": "0.35",
            },
        )


def _minigrid_agent(cell: ET.Element, x0: float, y0: float) -> None:
    """The agent as an arrow pointing up: the egocentric view always faces the top row."""
    s = _CELL
    points = (
        (x0 + s / 2, y0 + s * 0.12),
        (x0 + s * 0.85, y0 + s * 0.88),
        (x0 + s / 2, y0 + s * 0.7),
        (x0 + s * 0.15, y0 + s * 0.88),
    )
    ET.SubElement(
        cell,
        "polygon",
        {
            "points": " ".join(f"{px:g},{py:g}" for px, py in points),
            "fill": "#ff4d4d",
            "stroke": "#fff",
            "stroke-width": "1.5",
            "class": "agent",
        },
    )


def minigrid_svg(state: MinigridState) -> str:
    """The egocentric view: row 0 is the farthest, the agent at the bottom middle, facing up.

    The agent's own cell shows what it carries (Minigrid puts the carried object there), drawn
    small beside the arrow.
    """
    size = len(state.image)
    ax, ay = agent_cell(state)
    facing = DIRECTIONS[state.direction]
    width, height = size * _CELL, size * _CELL + _CAPTION
    root = _svg(width, height, f"Minigrid view {size}×{size}, the agent facing {facing}")
    grid = ET.SubElement(root, "g", {"class": "grid"})
    carrying = "nothing"
    for y in range(size):
        for x in range(size):
            obj, color, door_index = state.image[x][y]
            kind, colour = OBJECTS[obj], COLORS[color]
            door = DOOR_STATES[door_index] if kind == "door" else ""
            x0, y0 = x * _CELL, y * _CELL
            is_agent = (x, y) == (ax, ay)
            cell = ET.SubElement(
                grid,
                "g",
                {
                    "class": "cell",
                    "data-x": str(x),
                    "data-y": str(y),
                    "data-object": kind,
                    "data-color": colour,
                    **({"data-door": door} if door else {}),
                    **({"data-agent": "true"} if is_agent else {}),
                },
            )
            ground = "empty" if is_agent else kind
            ET.SubElement(
                cell,
                "rect",
                {
                    "x": f"{x0:g}",
                    "y": f"{y0:g}",
                    "width": f"{_CELL:g}",
                    "height": f"{_CELL:g}",
                    "fill": _MINIGRID_GROUND.get(ground, _MINIGRID_GROUND["empty"]),
                    "stroke": "#444",
                    "stroke-width": "0.5",
                    "class": "ground",
                },
            )
            described = f"{door + ' ' if door else ''}{colour} {kind}"
            if is_agent:
                _minigrid_agent(cell, x0, y0)
                if kind not in ("unseen", "empty", "agent"):
                    carrying = f"{colour} {kind}"
                    # Half size in the cell's bottom-right corner, beside the arrow.
                    held = ET.SubElement(
                        cell,
                        "g",
                        {
                            "class": "carried",
                            "transform": f"translate({x0 + _CELL / 2:g} {y0 + _CELL / 2:g}) "
                            "scale(0.5)",
                        },
                    )
                    _minigrid_object(held, kind, _MINIGRID_RGB[colour], door, 0, 0)
                described = f"you, facing {facing}, carrying {carrying}"
            elif kind not in ("unseen", "empty", "wall", "lava", "goal", "agent"):
                _minigrid_object(cell, kind, _MINIGRID_RGB[colour], door, x0, y0)
            elif kind in ("wall", "unseen", "empty"):
                described = kind
            ET.SubElement(cell, "title").text = f"({x}, {y}): {described}"
    caption = ET.SubElement(
        root,
        "text",
        {
            "x": f"{width / 2:g}",
            "y": f"{size * _CELL + 16:g}",
            "text-anchor": "middle",
            "font-family": "sans-serif",
            "font-size": "12",
            "fill": "currentColor",
            "class": "caption",
        },
    )
    caption.text = f"facing {facing} · carrying {carrying}"
    return _to_text(root)


# --- TicTacToe -----------------------------------------------------------------------------

_TTT_CELL = 72
_TTT_MARKS = {"X": "#2f6fde", "O": "#d9480f"}


def tictactoe_svg(state: TicTacToeState) -> str:
    """The 3×3 board with each cell's number as the actions number them (row r holds cells
    3r, 3r+1, 3r+2), the marks, and the legal moves shaded."""
    s = _TTT_CELL
    margin = 2  # the outer lines' full width inside the picture
    width, height = 3 * s + 2 * margin, 3 * s + 2 * margin + _CAPTION
    legal = set(state.legal)
    root = _svg(width, height, f"TicTacToe board, {state.to_move} to move")
    grid = ET.SubElement(root, "g", {"class": "grid", "transform": f"translate({margin} {margin})"})
    for k, mark in enumerate(state.board):
        row, column = divmod(k, 3)
        x0, y0 = column * s, row * s
        cell = ET.SubElement(
            grid,
            "g",
            {
                "class": "cell",
                "data-cell": str(k),
                "data-x": str(column),
                "data-y": str(row),
                "data-mark": mark,
                "data-legal": "true" if k in legal else "false",
            },
        )
        ET.SubElement(
            cell,
            "rect",
            {
                "x": f"{x0:g}",
                "y": f"{y0:g}",
                "width": f"{s:g}",
                "height": f"{s:g}",
                "fill": "#eef6ee" if k in legal else "#ffffff",
                "stroke": "#1d2330",
                "stroke-width": "2",
                "class": "ground",
            },
        )
        number = ET.SubElement(
            cell,
            "text",
            {
                "x": f"{x0 + 6:g}",
                "y": f"{y0 + 16:g}",
                "font-family": "sans-serif",
                "font-size": "13",
                "fill": "#6b7280",
                "class": "number",
            },
        )
        number.text = str(k)
        pad = s * 0.25
        if mark == "X":
            ET.SubElement(
                cell,
                "path",
                {
                    "d": f"M{x0 + pad:g} {y0 + pad:g} L{x0 + s - pad:g} {y0 + s - pad:g} "
                    f"M{x0 + s - pad:g} {y0 + pad:g} L{x0 + pad:g} {y0 + s - pad:g}",
                    "stroke": _TTT_MARKS["X"],
                    "stroke-width": "7",
                    "stroke-linecap": "round",
                    "class": "mark mark-x",
                },
            )
        elif mark == "O":
            ET.SubElement(
                cell,
                "circle",
                {
                    "cx": f"{x0 + s / 2:g}",
                    "cy": f"{y0 + s / 2:g}",
                    "r": f"{s / 2 - pad:g}",
                    "fill": "none",
                    "stroke": _TTT_MARKS["O"],
                    "stroke-width": "7",
                    "class": "mark mark-o",
                },
            )
        shown = mark or ("empty, legal" if k in legal else "empty")
        ET.SubElement(cell, "title").text = f"cell {k} (row {row}, column {column}): {shown}"
    caption = ET.SubElement(
        root,
        "text",
        {
            "x": f"{width / 2:g}",
            "y": f"{3 * s + 2 * margin + 16:g}",
            "text-anchor": "middle",
            "font-family": "sans-serif",
            "font-size": "12",
            "fill": "currentColor",
            "class": "caption",
        },
    )
    caption.text = f"{state.to_move} to move · legal: {', '.join(map(str, state.legal))}"
    return _to_text(root)


# --- Deal-or-No-Deal ------------------------------------------------------------------------

_DOND_ROW = 44
_DOND_TOKEN = 18
_DOND_OFFER_X = 160
_DOND_ASKED_X = 360
_DOND_COLUMNS = (
    ("item", 8),
    ("my value", 92),
    ("offered to me: ■ mine, □ theirs", _DOND_OFFER_X),
    ("I asked", _DOND_ASKED_X),
)
_DOND_WIDTH = 440


def _dond_text(parent: ET.Element, x: float, y: float, text: str, **attrs: str) -> None:
    node = ET.SubElement(
        parent,
        "text",
        {
            "x": f"{x:g}",
            "y": f"{y:g}",
            "font-family": "sans-serif",
            "font-size": "13",
            "fill": "currentColor",
            **attrs,
        },
    )
    node.text = text


def dond_svg(state: DondState) -> str:
    """One row per item: its name and my value of one, then its count as tokens, those the
    partner's latest offer gives me filled (the rest it keeps), and my own last ask. The
    partner's values are private to it, so they are not in the state and not drawn."""
    offer, asked = state.partner_offer, state.my_last_offer
    height = _DOND_ROW * (len(ITEMS) + 1) + _CAPTION + 8
    root = _svg(_DOND_WIDTH, height, "Deal-or-No-Deal: the items, my values and the offers")
    head = ET.SubElement(root, "g", {"class": "header"})
    for title, x in _DOND_COLUMNS:
        _dond_text(head, x, 24, title, fill="#6b7280", **{"font-size": "12"})
    grid = ET.SubElement(root, "g", {"class": "grid"})
    for i, item in enumerate(ITEMS):
        y0 = _DOND_ROW * (i + 1)
        count, value = state.counts[i], state.my_values[i]
        offered = offer[i] if offer is not None else None
        cell = ET.SubElement(
            grid,
            "g",
            {
                "class": "cell",
                "data-item": item,
                "data-count": str(count),
                "data-value": str(value),
                **({"data-offered": str(offered)} if offered is not None else {}),
                **({"data-asked": str(asked[i])} if asked is not None else {}),
            },
        )
        ET.SubElement(
            cell,
            "rect",
            {
                "x": "0",
                "y": f"{y0:g}",
                "width": f"{_DOND_WIDTH:g}",
                "height": f"{_DOND_ROW:g}",
                "fill": "#f6f7f9" if i % 2 == 0 else "#ffffff",
                "class": "ground",
            },
        )
        middle = y0 + _DOND_ROW / 2
        _dond_text(cell, 8, middle + 5, f"{count} × {item}", **{"font-weight": "600"})
        _dond_text(cell, 92, middle + 5, str(value))
        for t in range(count):
            mine = offered is not None and t < offered
            ET.SubElement(
                cell,
                "rect",
                {
                    "x": f"{_DOND_OFFER_X + t * (_DOND_TOKEN + 6):g}",
                    "y": f"{middle - _DOND_TOKEN / 2:g}",
                    "width": f"{_DOND_TOKEN:g}",
                    "height": f"{_DOND_TOKEN:g}",
                    "rx": "4",
                    "fill": "#2f6fde" if mine else "none",
                    "stroke": "#2f6fde",
                    "stroke-width": "2",
                    "class": "token offered" if mine else "token",
                },
            )
        _dond_text(cell, _DOND_ASKED_X, middle + 5, str(asked[i]) if asked is not None else "—")
        shown = f"{count} {item}, worth {value} each to me"
        if offered is not None:
            shown += f"; the partner offers me {offered}"
        ET.SubElement(cell, "title").text = shown
    last = state.partner_last_act.value if state.partner_last_act is not None else "not moved yet"
    summary = f"partner: {last}"
    if offer is not None:
        summary += f" · its offer is worth {worth(state.my_values, offer)} of {TOTAL_VALUE} to me"
    summary += f" · {state.turns_remaining} turns left"
    _dond_text(
        root,
        _DOND_WIDTH / 2,
        height - 10,
        summary,
        **{"text-anchor": "middle", "font-size": "12", "class": "caption"},
    )
    return _to_text(root)


SVG_RENDERERS: Mapping[str, Callable[[Any], str]] = {
    "minigrid": minigrid_svg,
    "tictactoe": tictactoe_svg,
    "dond": dond_svg,
}
"""Domain name -> its renderer, called with the request's validated ``state``."""
