"""Minigrid's state encoders (thesis Table 5.2): the state written as ASCII, natural
language, tuples or relative positions, each with its legend."""

from __future__ import annotations

from collections.abc import Callable

from hintrl_schemas.domains.minigrid import (
    COLORS,
    DIRECTIONS,
    DOOR_STATES,
    OBJECTS,
    MinigridEncoding,
    MinigridState,
    SeenObject,
    agent_cell,
    carried,
    is_full_grid,
    visible_objects,
)

# State encoders (thesis Table 5.2) ----------------------------------------------------------


def _name(o: SeenObject) -> str:
    return f"{o.door_state} {o.color} door" if o.door_state else f"{o.color} {o.kind}"


def _relative(o: SeenObject, state: MinigridState) -> str:
    ax, ay = agent_cell(state)
    ahead, side = ay - o.y, o.x - ax
    parts = []
    if ahead:
        parts.append(f"{ahead} ahead" if ahead > 0 else f"{-ahead} behind")
    if side:
        parts.append(f"{abs(side)} to the {'right' if side > 0 else 'left'}")
    return " and ".join(parts) or "here"


# Two characters a cell: the object, then its colour (or the door's state).
_CELL_GLYPH = {"unseen": "??", "empty": "..", "wall": "##", "floor": "__", "lava": "~~"}
_KIND_GLYPH = {"key": "K", "ball": "B", "box": "X", "goal": "G", "door": "D"}
_DOOR_GLYPH = {"open": "o", "closed": "c", "locked": "l"}
ASCII_LEGEND = (
    "Legend: each cell is two characters. '^^' is you, facing up (towards the top row). "
    "'..' empty floor, '##' wall, '??' not visible, '~~' lava. Objects are a letter and a "
    "colour: K key, B ball, X box, G goal; colours r red, g green, b blue, p purple, y yellow, "
    "e grey (e.g. 'Kr' is a red key). Doors are 'D' and their state: 'Do' open, 'Dc' closed, "
    "'Dl' locked."
)


# The agent in a full grid, by direction (east, south, west, north).
_AGENT_GLYPH = (">>", "vv", "<<", "^^")
FULL_GRID_LEGEND = ASCII_LEGEND.replace(
    "'^^' is you, facing up (towards the top row).",
    "'>>', 'vv', '<<' and '^^' are you, facing east (right), south (down), west (left) or "
    "north (up).",
)


def encode_ascii(state: MinigridState, goal: str) -> str:
    """The view as a fixed-width grid, top row farthest from the agent; a full grid as it
    is, north up, the agent's glyph pointing where it faces."""
    ax, ay = agent_cell(state)
    full = is_full_grid(state)
    rows = []
    for y in range(len(state.image[0])):
        cells = []
        for x in range(len(state.image)):
            obj, color, door_state = state.image[x][y]
            kind = OBJECTS[obj]
            if (x, y) == (ax, ay):
                cells.append(_AGENT_GLYPH[state.direction] if full else "^^")
            elif kind in _CELL_GLYPH:
                cells.append(_CELL_GLYPH[kind])
            elif kind == "door":
                cells.append("D" + _DOOR_GLYPH[DOOR_STATES[door_state]])
            else:
                colour = "e" if COLORS[color] == "grey" else COLORS[color][0]
                cells.append(_KIND_GLYPH.get(kind, "?") + colour)
        rows.append(" ".join(cells))
    holding = "not shown" if full else carried(state) or "nothing"
    footer = f"You carry: {holding}. You face {DIRECTIONS[state.direction]}."
    return "\n".join([*rows, footer])


def encode_natural(state: MinigridState, goal: str) -> str:
    objects = visible_objects(state)
    ax, ay = agent_cell(state)
    front = OBJECTS[state.image[ax][ay - 1][0]]
    lines = [f"You face {DIRECTIONS[state.direction]}. In front of you is {_article(front)}."]
    if objects:
        lines.append(
            "You see " + ", ".join(f"a {_name(o)} ({_relative(o, state)})" for o in objects) + "."
        )
    else:
        lines.append("You see no objects.")
    lines.append(f"You carry {carried(state) or 'nothing'}.")
    return " ".join(lines)


def _article(kind: str) -> str:
    return {"empty": "an empty cell", "unseen": "something you cannot see"}.get(kind, f"a {kind}")


def encode_tuples(state: MinigridState, goal: str) -> str:
    """Objects as (name, (x, y)) with the agent at its view coordinates."""
    ax, ay = agent_cell(state)
    items = ", ".join(f"({_name(o)}, ({o.x}, {o.y}))" for o in visible_objects(state))
    return f"agent: ({ax}, {ay}) facing up; objects: [{items}]"


def encode_relative(state: MinigridState, goal: str) -> str:
    objects = visible_objects(state)
    if not objects:
        return "No objects in view."
    return "\n".join(f"{_name(o).capitalize()}: {_relative(o, state)}" for o in objects)


ENCODERS: dict[MinigridEncoding, Callable[[MinigridState, str], str]] = {
    MinigridEncoding.ascii: encode_ascii,
    MinigridEncoding.natural: encode_natural,
    MinigridEncoding.tuples: encode_tuples,
    MinigridEncoding.relative: encode_relative,
}
