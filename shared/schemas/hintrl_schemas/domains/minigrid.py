"""Minigrid/BabyAI: action set, the state as Minigrid observes it, and its text encodings.

The state on the wire is Minigrid's own egocentric observation: ``image`` exactly as
``obs["image"].tolist()`` gives it (indexed ``[x][y]``, each cell ``[object, colour, state]``)
and ``direction``. In that view the agent stands at ``(size // 2, size - 1)`` facing up
(towards ``y = 0``), and its own cell shows what it carries.

>>> state = MinigridState(image=[[[1, 0, 0]] * 7] * 7, direction=0)
>>> agent_cell(state)
(3, 6)
>>> parse_mission("pick up the red ball on your left")
Target(verb='pickup', kind='ball', color='red')
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from enum import StrEnum
from typing import Annotated, Literal

from msgspec import Meta, Raw, Struct
from pydantic import BaseModel, ConfigDict, Field, field_validator

from hintrl_schemas.base import MAX_HISTORY, Encoding, HintRequestBase
from hintrl_schemas.domains.base import DomainSpec
from hintrl_schemas.wire import WireRequestBase, canonical_raw

# Minigrid's own index tables (minigrid.core.constants); a test checks they still agree.
OBJECTS = (
    "unseen",
    "empty",
    "wall",
    "floor",
    "door",
    "key",
    "ball",
    "box",
    "goal",
    "lava",
    "agent",
)
COLORS = ("red", "green", "blue", "purple", "yellow", "grey")
DOOR_STATES = ("open", "closed", "locked")
DIRECTIONS = ("east", "south", "west", "north")

MIN_VIEW, MAX_VIEW = 3, 15


class MinigridAction(StrEnum):
    """Minigrid's ``Actions``, in index order."""

    left = "left"
    right = "right"
    forward = "forward"
    pickup = "pickup"
    drop = "drop"
    toggle = "toggle"
    done = "done"


ACTIONS: tuple[str, ...] = tuple(a.value for a in MinigridAction)

ObjectIndex = Annotated[int, Field(ge=0, le=len(OBJECTS) - 1, strict=True)]
ColorIndex = Annotated[int, Field(ge=0, le=len(COLORS) - 1, strict=True)]
StateIndex = Annotated[int, Field(ge=0, le=len(DOOR_STATES) - 1, strict=True)]
Cell = tuple[ObjectIndex, ColorIndex, StateIndex]
Column = Annotated[list[Cell], Field(min_length=MIN_VIEW, max_length=MAX_VIEW)]


class MinigridState(BaseModel):
    """Minigrid's partial observation (``obs["image"].tolist()`` and ``obs["direction"]``)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    image: Annotated[list[Column], Field(min_length=MIN_VIEW, max_length=MAX_VIEW)] = Field(
        description="agent_view_size × agent_view_size × 3 (7×7×3 by default), indexed [x][y]."
    )
    direction: Annotated[int, Field(ge=0, le=3, strict=True)] = Field(
        description="0 east, 1 south, 2 west, 3 north."
    )

    @field_validator("image")
    @classmethod
    def _square_odd_view(cls, image: list[list[Cell]]) -> list[list[Cell]]:
        size = len(image)
        if size % 2 == 0:
            raise ValueError(f"the view must have an odd size, got {size} columns")
        for x, column in enumerate(image):
            if len(column) != size:
                raise ValueError(
                    f"column {x} has {len(column)} cells, expected {size} (a square view)"
                )
        return image


class MinigridHintRequest(HintRequestBase):
    domain: Literal["minigrid"] = "minigrid"
    state: MinigridState
    history: Annotated[list[MinigridAction], Field(max_length=MAX_HISTORY)] = Field(
        default_factory=list, description="The last p actions, oldest first."
    )


class MinigridWireState(Struct, frozen=True, forbid_unknown_fields=True):
    """``MinigridState`` for the hot path: the image stays raw JSON (``hintrl_schemas.wire``)."""

    image: Raw
    direction: Annotated[int, Meta(ge=0, le=3)]

    def __post_init__(self) -> None:
        canonical_raw(self, "image")


class MinigridWireRequest(WireRequestBase, frozen=True, tag="minigrid"):
    state: MinigridWireState
    history: Annotated[list[MinigridAction], Meta(max_length=MAX_HISTORY)] = []  # noqa: RUF012 - msgspec copies it


@dataclass(frozen=True)
class SeenObject:
    kind: str
    color: str
    door_state: str | None
    x: int
    y: int


@dataclass(frozen=True)
class Target:
    verb: Literal["goto", "open", "pickup", "put"]
    kind: str
    color: str | None


_MISSION = re.compile(
    r"\b(?P<verb>go to|open|pick up|put)\s+(?:the|a)\s+"
    rf"(?:(?P<color>{'|'.join(COLORS)})\s+)?(?P<kind>key|ball|box|door|goal|object)\b"
)
_VERBS: dict[str, Literal["goto", "open", "pickup", "put"]] = {
    "go to": "goto",
    "open": "open",
    "pick up": "pickup",
    "put": "put",
}


def parse_mission(goal: str) -> Target | None:
    """The first BabyAI instruction in ``goal``, or None when there is none."""
    match = _MISSION.search(goal.lower())
    if match is None:
        return None
    return Target(_VERBS[match["verb"]], match["kind"], match["color"])


def agent_cell(state: MinigridState) -> tuple[int, int]:
    size = len(state.image)
    return size // 2, size - 1


def visible_objects(state: MinigridState) -> list[SeenObject]:
    """Objects in view other than floor, walls and empty cells, nearest rows first."""
    ax, ay = agent_cell(state)
    seen = []
    for x, column in enumerate(state.image):
        for y, (obj, color, door_state) in enumerate(column):
            kind = OBJECTS[obj]
            if kind in ("unseen", "empty", "wall", "floor", "agent") or (x, y) == (ax, ay):
                continue
            seen.append(
                SeenObject(
                    kind, COLORS[color], DOOR_STATES[door_state] if kind == "door" else None, x, y
                )
            )
    seen.sort(key=lambda o: (ay - o.y, abs(o.x - ax), o.x))
    return seen


def carried(state: MinigridState) -> str | None:
    obj, color, _ = state.image[agent_cell(state)[0]][agent_cell(state)[1]]
    kind = OBJECTS[obj]
    return None if kind in ("unseen", "empty", "agent") else f"{COLORS[color]} {kind}"


def _name(o: SeenObject) -> str:
    return f"{o.door_state} {o.color} door" if o.door_state else f"{o.color} {o.kind}"


def _relative(o: SeenObject, state: MinigridState) -> str:
    ax, ay = agent_cell(state)
    ahead, side = ay - o.y, o.x - ax
    parts = []
    if ahead:
        parts.append(f"{ahead} ahead")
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


def encode_ascii(state: MinigridState, goal: str) -> str:
    """The view as a fixed-width grid, top row farthest from the agent."""
    ax, ay = agent_cell(state)
    size = len(state.image)
    rows = []
    for y in range(size):
        cells = []
        for x in range(size):
            obj, color, door_state = state.image[x][y]
            kind = OBJECTS[obj]
            if (x, y) == (ax, ay):
                cells.append("^^")
            elif kind in _CELL_GLYPH:
                cells.append(_CELL_GLYPH[kind])
            elif kind == "door":
                cells.append("D" + _DOOR_GLYPH[DOOR_STATES[door_state]])
            else:
                colour = "e" if COLORS[color] == "grey" else COLORS[color][0]
                cells.append(_KIND_GLYPH.get(kind, "?") + colour)
        rows.append(" ".join(cells))
    holding = carried(state)
    footer = f"You carry: {holding or 'nothing'}. You face {DIRECTIONS[state.direction]}."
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


SPEC = DomainSpec(
    name="minigrid",
    actions=ACTIONS,
    request_model=MinigridHintRequest,
    wire_model=MinigridWireRequest,
    encoders={
        Encoding.ascii: encode_ascii,
        Encoding.natural: encode_natural,
        Encoding.tuples: encode_tuples,
        Encoding.relative: encode_relative,
    },
)
