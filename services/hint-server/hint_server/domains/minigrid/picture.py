"""The prompt lab's picture of a Minigrid state, in Minigrid's own palette."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from hint_server import svg
from hintrl_schemas.domains.minigrid import (
    COLORS,
    DIRECTIONS,
    DOOR_STATES,
    OBJECTS,
    MinigridState,
    agent_cell,
    is_full_grid,
)

# The prompt lab's picture ----------------------------------------------------------------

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


def _minigrid_agent(cell: ET.Element, x0: float, y0: float, turn: int = 0) -> None:
    """The agent as an arrow pointing up (the egocentric view always faces the top row),
    turned ``turn`` degrees clockwise (a full grid is drawn north up)."""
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
            **({"transform": f"rotate({turn} {x0 + s / 2:g} {y0 + s / 2:g})"} if turn else {}),
        },
    )


def draw(state: MinigridState) -> str:
    """The egocentric view: row 0 is the farthest, the agent at the bottom middle, facing up.

    The agent's own cell shows what it carries (Minigrid puts the carried object there), drawn
    small beside the arrow. A full grid (``--hint-view full``'s state) is drawn as it is,
    north up, the arrow pointing where the agent faces; it does not show what is carried.
    """
    full = is_full_grid(state)
    columns, rows = len(state.image), len(state.image[0])
    ax, ay = agent_cell(state)
    facing = DIRECTIONS[state.direction]
    # The arrow points up; east is a quarter turn clockwise from north, and so on.
    turn = (state.direction + 1) % 4 * 90 if full else 0
    width, height = columns * _CELL, rows * _CELL + svg.CAPTION
    what = "full grid" if full else "view"
    root = svg.document(
        width, height, f"Minigrid {what} {columns}×{rows}, the agent facing {facing}"
    )
    grid = ET.SubElement(root, "g", {"class": "grid"})
    carrying = "not shown" if full else "nothing"
    for y in range(rows):
        for x in range(columns):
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
                _minigrid_agent(cell, x0, y0, turn)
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
    svg.caption(root, width / 2, rows * _CELL + 16, f"facing {facing} · carrying {carrying}")
    return svg.to_text(root)
