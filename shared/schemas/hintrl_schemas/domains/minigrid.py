"""Minigrid/BabyAI: action set, options, the state as Minigrid observes it, and what the
server and the trainer both read from it (the mission, the objects in view).

The state on the wire is Minigrid's own observation: ``image`` exactly as
``obs["image"].tolist()`` gives it (indexed ``[x][y]``, each cell ``[object, colour, state]``)
and ``direction``. It is one of two kinds:

- the egocentric view (the default): square and odd, 3 to 15 cells; the agent stands at
  ``(size // 2, size - 1)`` facing up (towards ``y = 0``), and its own cell shows what it
  carries;
- the full grid (``FullyObsWrapper``, the thesis's observation): rectangular, up to
  ``MAX_GRID`` cells a side, with exactly one agent cell ``[10, colour, direction]``, which
  gives the agent's position and direction (what it carries is not shown).
  ``egocentric(state)`` turns it so that the agent faces up, as in a view, without cropping.

>>> MinigridHintRequest.model_validate(EXAMPLE_REQUEST).options == MinigridOptions()
True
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
from types import MappingProxyType
from typing import Annotated, Any, Final, Literal

from msgspec import Meta, Raw, Struct
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from hintrl_schemas.base import MAX_HISTORY, HintRequestBase, OptionsBase, Prompting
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
MAX_GRID = 25
"""A full grid's largest side: BabyAI's largest levels are 22×22 (GoTo, GoToObjMaze, OpenDoor),
Minigrid's (MultiRoom, WFC) 25×25."""
AGENT = OBJECTS.index("agent")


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


class MinigridEncoding(StrEnum):
    """How the state is written into the prompt (thesis Table 5.2)."""

    ascii = "ascii"
    natural = "natural"
    tuples = "tuples"
    relative = "relative"


class MinigridAbstraction(StrEnum):
    """What the model answers with (thesis Table 5.3); always mapped to a primitive action."""

    primitive = "primitive"
    subgoal = "subgoal"
    instruction = "instruction"


DEFAULT_OPTIONS: Final[MappingProxyType[str, Any]] = MappingProxyType(
    {"encoding": "relative", "prompting": "zero_shot", "abstraction": "instruction"}
)
"""The options a request gets for each one it leaves out, as a client writes them: set here
and nowhere else (the pydantic model, the wire struct and the trainer read them)."""


class MinigridOptions(OptionsBase):
    encoding: MinigridEncoding = MinigridEncoding(DEFAULT_OPTIONS["encoding"])
    prompting: Prompting = Prompting(DEFAULT_OPTIONS["prompting"])
    abstraction: MinigridAbstraction = MinigridAbstraction(DEFAULT_OPTIONS["abstraction"])


class MinigridWireOptions(Struct, frozen=True, forbid_unknown_fields=True):
    encoding: MinigridEncoding = MinigridEncoding(DEFAULT_OPTIONS["encoding"])
    prompting: Prompting = Prompting(DEFAULT_OPTIONS["prompting"])
    abstraction: MinigridAbstraction = MinigridAbstraction(DEFAULT_OPTIONS["abstraction"])


ObjectIndex = Annotated[int, Field(ge=0, le=len(OBJECTS) - 1, strict=True)]
ColorIndex = Annotated[int, Field(ge=0, le=len(COLORS) - 1, strict=True)]
# A door's state, or the agent cell's direction (0..3) in a full grid; the validator keeps
# 3 to the agent cell.
StateIndex = Annotated[int, Field(ge=0, le=3, strict=True)]
Cell = tuple[ObjectIndex, ColorIndex, StateIndex]
Column = Annotated[list[Cell], Field(min_length=MIN_VIEW, max_length=MAX_GRID)]


class MinigridState(BaseModel):
    """Minigrid's observation (``obs["image"].tolist()`` and ``obs["direction"]``): the
    egocentric view, or the full grid with its agent cell."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    image: Annotated[list[Column], Field(min_length=MIN_VIEW, max_length=MAX_GRID)] = Field(
        description="The egocentric view, agent_view_size × agent_view_size × 3 (7×7×3 by "
        "default), or the full grid (width × height × 3, one agent cell [10, colour, "
        "direction]), indexed [x][y]."
    )
    direction: Annotated[int, Field(ge=0, le=3, strict=True)] = Field(
        description="0 east, 1 south, 2 west, 3 north."
    )

    @field_validator("image")
    @classmethod
    def _view_or_grid(cls, image: list[list[Cell]]) -> list[list[Cell]]:
        agents = [
            (x, y) for x, c in enumerate(image) for y, cell in enumerate(c) if cell[0] == AGENT
        ]
        if agents:
            return _full_grid(image, agents)
        size = len(image)
        if size % 2 == 0:
            raise ValueError(f"the view must have an odd size, got {size} columns")
        if size > MAX_VIEW:
            raise ValueError(f"a view has at most {MAX_VIEW} columns, got {size}")
        for x, column in enumerate(image):
            if len(column) != size:
                raise ValueError(
                    f"column {x} has {len(column)} cells, expected {size} (a square view)"
                )
        _door_states_only(image)
        return image

    @model_validator(mode="after")
    def _agent_faces_direction(self) -> MinigridState:
        if is_full_grid(self):
            x, y = agent_cell(self)
            if self.image[x][y][2] != self.direction:
                raise ValueError(
                    f"the agent cell ({x}, {y}) faces {self.image[x][y][2]}, "
                    f"direction is {self.direction}"
                )
        return self


def _full_grid(image: list[list[Cell]], agents: list[tuple[int, int]]) -> list[list[Cell]]:
    if len(agents) > 1:
        raise ValueError(f"a full grid has one agent cell, got {len(agents)}: {agents}")
    height = len(image[0])
    for x, column in enumerate(image):
        if len(column) != height:
            raise ValueError(f"column {x} has {len(column)} cells, expected {height} (a grid)")
    _door_states_only(image, skip=agents[0])
    return image


def _door_states_only(image: list[list[Cell]], skip: tuple[int, int] | None = None) -> None:
    for x, column in enumerate(image):
        for y, cell in enumerate(column):
            if cell[2] >= len(DOOR_STATES) and (x, y) != skip:
                raise ValueError(
                    f"cell ({x}, {y}) has state {cell[2]}: only the agent cell of a full grid "
                    f"has one above {len(DOOR_STATES) - 1}"
                )


class MinigridHintRequest(HintRequestBase):
    domain: Literal["minigrid"]
    options: MinigridOptions = Field(default_factory=MinigridOptions)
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
    options: MinigridWireOptions = MinigridWireOptions()
    history: Annotated[list[MinigridAction], Meta(max_length=MAX_HISTORY)] = []  # noqa: RUF012 - msgspec copies it


EXAMPLE_REQUEST: Final[dict[str, Any]] = {
    # BabyAI-GoToObj-v0 seen from the start: a red ball two cells ahead and one to the left.
    "domain": "minigrid",
    "state": {
        "image": [
            [[2, 5, 0]] * 7,
            [[2, 5, 0]] + [[1, 0, 0]] * 6,
            [[2, 5, 0]] + [[1, 0, 0]] * 3 + [[6, 0, 0]] + [[1, 0, 0]] * 2,
            [[2, 5, 0]] + [[1, 0, 0]] * 6,
            [[2, 5, 0]] + [[1, 0, 0]] * 6,
            [[2, 5, 0]] + [[1, 0, 0]] * 6,
            [[2, 5, 0]] * 7,
        ],
        "direction": 3,
    },
    "goal": "go to the red ball",
    "history": ["left", "forward"],
    "options": dict(DEFAULT_OPTIONS),
    "deadline_ms": 500,
}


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


def is_full_grid(state: MinigridState) -> bool:
    """Whether ``state`` is a full grid (it has an agent cell) rather than a view."""
    return any(cell[0] == AGENT for column in state.image for cell in column)


def agent_cell(state: MinigridState) -> tuple[int, int]:
    """Where the agent stands: its cell in a full grid, the bottom centre of a view."""
    for x, column in enumerate(state.image):
        for y, cell in enumerate(column):
            if cell[0] == AGENT:
                return x, y
    size = len(state.image)
    return size // 2, size - 1


def egocentric(state: MinigridState) -> MinigridState:
    """A full grid turned so that the agent faces up (towards ``y = 0``), as it does in a
    view, and nothing cropped; a view as it is. Minigrid builds its view the same way: it
    turns the grid left ``direction + 1`` times (``Grid.rotate_left``)."""
    if not is_full_grid(state):
        return state
    image = [list(column) for column in state.image]
    for _ in range((state.direction + 1) % 4):
        width, height = len(image), len(image[0])
        # rotate_left: the cell at (i, j) goes to (j, width - 1 - i).
        turned = [[image[0][0]] * width for _ in range(height)]
        for i in range(width):
            for j in range(height):
                turned[j][width - 1 - i] = image[i][j]
        image = turned
    return MinigridState.model_construct(image=image, direction=state.direction)


def visible_objects(state: MinigridState) -> list[SeenObject]:
    """Objects in view (or in a full grid) other than floor, walls and empty cells, nearest
    rows ahead first, then those behind."""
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
    # Behind the agent is only in a full grid: after everything ahead.
    seen.sort(key=lambda o: (o.y > ay, abs(ay - o.y), abs(o.x - ax), o.x))
    return seen


def carried(state: MinigridState) -> str | None:
    obj, color, _ = state.image[agent_cell(state)[0]][agent_cell(state)[1]]
    kind = OBJECTS[obj]
    return None if kind in ("unseen", "empty", "agent") else f"{COLORS[color]} {kind}"


SPEC = DomainSpec(
    name="minigrid",
    actions=ACTIONS,
    request_model=MinigridHintRequest,
    wire_model=MinigridWireRequest,
    options_model=MinigridOptions,
    example=EXAMPLE_REQUEST,
)
