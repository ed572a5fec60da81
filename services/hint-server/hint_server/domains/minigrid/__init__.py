"""Minigrid on the server: the prompt's wording, the state encoders, the answers each
abstraction allows, their mapping to a primitive action, and the mock backend's rule.

A subgoal (``GoTo(red key)``, ``Pickup(red key)``, ``Open(blue door)``, ``Drop()``,
``Explore()``) or an instruction (``go to the red key``) becomes a primitive action by one
deterministic step rule: turn toward the object and walk to it when it is in view, act on it
when it is directly ahead, and otherwise explore (forward while the way is free, else turn
right). The mock backend applies the same rule to the mission.

A full grid (the thesis's observation) is written as it is by the ASCII encoding, the agent's
glyph pointing where it faces; every other encoding, the answers and the rule read it turned
so that the agent faces up (``egocentric``), as in a view, with objects behind it too.

>>> from hintrl_schemas.domains.minigrid import EXAMPLE_REQUEST, MinigridOptions
>>> request = MinigridHintRequest.model_validate(EXAMPLE_REQUEST)
>>> mock_rule(request)  # the default abstraction is the instruction
'go to the red ball'
>>> subgoal = request.model_copy(update={"options": MinigridOptions(abstraction="subgoal")})
>>> mock_rule(subgoal), to_action(subgoal, "Pickup(red ball)")
('GoTo(red ball)', 'forward')
>>> to_action(subgoal, "GoTo(purple box)") is None  # nothing of the kind in view
True
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from functools import cache

from hint_server import svg
from hint_server.domains.base import ServerDomain
from hintrl_schemas.domains.minigrid import (
    ACTIONS,
    COLORS,
    DIRECTIONS,
    DOOR_STATES,
    EXAMPLE_REQUEST,
    OBJECTS,
    MinigridAbstraction,
    MinigridEncoding,
    MinigridHintRequest,
    MinigridState,
    SeenObject,
    Target,
    agent_cell,
    carried,
    egocentric,
    is_full_grid,
    parse_mission,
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


_ENCODERS: dict[MinigridEncoding, Callable[[MinigridState, str], str]] = {
    MinigridEncoding.ascii: encode_ascii,
    MinigridEncoding.natural: encode_natural,
    MinigridEncoding.tuples: encode_tuples,
    MinigridEncoding.relative: encode_relative,
}


# The step rule ----------------------------------------------------------------------------

_PASSABLE = {"empty", "floor", "goal"}
_ACT_ON = {"goto": "done", "open": "toggle", "pickup": "pickup"}
_PICKABLE = {"key", "ball", "box"}


def _front_is_free(state: MinigridState) -> bool:
    ax, ay = agent_cell(state)
    obj, _, door_state = state.image[ax][ay - 1]
    kind = OBJECTS[obj]
    return kind in _PASSABLE or (kind == "door" and door_state == 0)


def _matches(target: Target, seen: SeenObject) -> bool:
    if target.kind not in ("object", seen.kind):
        return False
    return target.color is None or seen.color == target.color


def explore(state: MinigridState) -> str:
    return "forward" if _front_is_free(state) else "right"


def step_toward(state: MinigridState, target: Target | None) -> str:
    """The next primitive action toward ``target``; exploration when it is not in view.

    A ``put`` target is the object to drop next to: what is carried is dropped on the free
    cell in front when the target is right behind it.
    """
    if target is None:
        return explore(state)
    ax, ay = agent_cell(state)
    for seen in visible_objects(state):
        if not _matches(target, seen):
            continue
        ahead, side = ay - seen.y, seen.x - ax
        if target.verb == "put" and side == 0 and ahead == 2 and _front_is_free(state):
            return "drop"
        if target.verb == "put" and side == 0 and ahead == 1:
            return "left"  # no free cell between: step aside first
        if side == 0 and ahead == 1:
            return _ACT_ON[target.verb]
        if ahead <= 0:  # beside or (in a full grid) behind: turn toward it
            return "left" if side < 0 else "right"
        if _front_is_free(state):
            return "forward"
        return "left" if side < 0 else "right"
    return explore(state)


# Answers in each abstraction ----------------------------------------------------------------

_SUBGOAL = re.compile(
    r"^(?P<verb>goto|pickup|open|drop|explore)\(\s*"
    rf"(?:(?:the\s+)?(?:(?P<color>{'|'.join(COLORS)})\s+)?(?P<kind>key|ball|box|door|goal))?"
    r"\s*\)$"
)
_SUBGOAL_VERBS = {"goto": "goto", "pickup": "pickup", "open": "open"}


def _named(seen: SeenObject) -> str:
    return f"{seen.color} {seen.kind}"


def _distinct_objects(state: MinigridState) -> list[SeenObject]:
    unique: dict[str, SeenObject] = {}
    for seen in visible_objects(state):
        unique.setdefault(_named(seen), seen)
    return list(unique.values())


# How each abstraction says each step; "{}" is the object ("red key").
_PHRASES: dict[MinigridAbstraction, dict[str, str]] = {
    MinigridAbstraction.subgoal: {
        "goto": "GoTo({})",
        "pickup": "Pickup({})",
        "open": "Open({})",
        "drop": "Drop()",
        "explore": "Explore()",
    },
    MinigridAbstraction.instruction: {
        "goto": "go to the {}",
        "pickup": "pick up the {}",
        "open": "open the {}",
        "drop": "drop what you carry",
        "explore": "explore",
    },
}


def _allowed(state: MinigridState, phrases: dict[str, str]) -> list[str]:
    answers = []
    for seen in _distinct_objects(state):
        answers.append(phrases["goto"].format(_named(seen)))
        if seen.kind in _PICKABLE:
            answers.append(phrases["pickup"].format(_named(seen)))
        if seen.kind == "door":
            answers.append(phrases["open"].format(_named(seen)))
    if carried(state) is not None:
        answers.append(phrases["drop"])
    answers.append(phrases["explore"])
    return answers


def candidates(request: MinigridHintRequest) -> list[str]:
    abstraction = request.options.abstraction
    if abstraction is MinigridAbstraction.primitive:
        return list(ACTIONS)
    return _allowed(request.state, _PHRASES[abstraction])


def _in_view(state: MinigridState, target: Target) -> bool:
    return any(_matches(target, seen) for seen in visible_objects(state))


def to_action(request: MinigridHintRequest, answer: str) -> str | None:
    """The primitive action an answer means in this state; None when it names nothing here."""
    text = " ".join(answer.strip().lower().split())
    state = request.state
    abstraction = request.options.abstraction
    if abstraction is MinigridAbstraction.primitive:
        return text if text in ACTIONS else None
    if abstraction is MinigridAbstraction.subgoal:
        match = _SUBGOAL.match(text.replace(" (", "("))
        if match is None:
            return None
        verb = match["verb"]
        if verb in ("drop", "explore"):
            if match["kind"] is not None:
                return None
            return "drop" if verb == "drop" else explore(state)
        if match["kind"] is None:
            return None
        target: Target | None = Target(
            _SUBGOAL_VERBS[verb],  # type: ignore[arg-type]
            match["kind"],
            match["color"],
        )
    elif text.startswith("drop"):
        return "drop"
    elif text == "explore":
        return explore(state)
    else:
        target = parse_mission(text)
    if target is None:
        return None
    # A subgoal about something out of view is not a plan for this state.
    return step_toward(state, target) if _in_view(state, target) else None


_NEXT_TO = re.compile(
    rf"\bnext to\s+(?:the|a)\s+(?:(?P<color>{'|'.join(COLORS)})\s+)?"
    r"(?P<kind>key|ball|box|door|goal|object)\b"
)


def _holds(state: MinigridState, target: Target) -> bool:
    holding = carried(state)
    if holding is None:
        return False
    color, kind = holding.split(" ", 1)
    return target.kind in ("object", kind) and target.color in (None, color)


def current_step(request: MinigridHintRequest) -> Target | None:
    """The part of the mission to do now: "put X next to Y" is first to pick X up, then to
    carry it next to Y (a ``put`` target naming Y)."""
    target = parse_mission(request.goal)
    if target is None or target.verb != "put":
        return target
    if not _holds(request.state, target):
        return Target("pickup", target.kind, target.color)
    match = _NEXT_TO.search(request.goal.lower())
    return None if match is None else Target("put", match["kind"], match["color"])


def mock_rule(request: MinigridHintRequest) -> str:
    """The mission's next step, said in the request's abstraction."""
    target = current_step(request)
    step = step_toward(request.state, target)
    abstraction = request.options.abstraction
    if abstraction is MinigridAbstraction.primitive:
        return step
    phrases = _PHRASES[abstraction]
    if target is None or not _in_view(request.state, target):
        return phrases["explore"]
    if target.verb == "put":
        return phrases["drop"] if step == "drop" else phrases["goto"].format(_target_name(target))
    return phrases[target.verb].format(_target_name(target))


def _target_name(target: Target) -> str:
    return " ".join(p for p in (target.color, target.kind) if p)


def _turned(request: MinigridHintRequest) -> MinigridHintRequest:
    """The request with a full grid turned as a view is (the rule reads views)."""
    if not is_full_grid(request.state):
        return request
    return request.model_copy(update={"state": egocentric(request.state)})


@cache
def _examples() -> tuple[MinigridHintRequest, ...]:
    near = MinigridHintRequest.model_validate(EXAMPLE_REQUEST)
    image = [list(column) for column in near.state.image]
    image[3][5] = (4, 2, 1)  # a closed blue door right in front
    door = MinigridHintRequest.model_validate(
        {
            "domain": "minigrid",
            "state": {"image": image, "direction": 0},
            "goal": "open the blue door",
        }
    )
    return (near, door)


_TASK = (
    "You guide an agent in a Minigrid/BabyAI grid world. The agent sees a square view in "
    "front of it. left and right turn in place; forward moves one cell ahead if it is "
    "free; pickup picks up the object in front; drop drops what is carried; toggle opens "
    "or closes the door in front; done ends the episode. A 'go to' task is done when the "
    "object is directly in front of the agent."
)
_FULL_TASK = _TASK.replace(
    "The agent sees a square view in front of it.", "The agent sees the whole grid."
)
_ANSWER_KIND = {
    MinigridAbstraction.primitive: "action",
    MinigridAbstraction.subgoal: "subgoal",
    MinigridAbstraction.instruction: "instruction",
}
_BRACKETS = "()[]<>."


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


def draw(state: MinigridState) -> str:
    """The egocentric view: row 0 is the farthest, the agent at the bottom middle, facing up.

    The agent's own cell shows what it carries (Minigrid puts the carried object there), drawn
    small beside the arrow.
    """
    size = len(state.image)
    ax, ay = agent_cell(state)
    facing = DIRECTIONS[state.direction]
    width, height = size * _CELL, size * _CELL + svg.CAPTION
    root = svg.document(width, height, f"Minigrid view {size}×{size}, the agent facing {facing}")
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
    svg.caption(root, width / 2, size * _CELL + 16, f"facing {facing} · carrying {carrying}")
    return svg.to_text(root)


class MinigridDomain(ServerDomain[MinigridHintRequest]):
    name = "minigrid"
    # 2: "put X next to Y" picks X up first; 3: full grids (objects behind: turn)
    rule_version = "3"

    def task(self, request: MinigridHintRequest) -> str:
        return _FULL_TASK if is_full_grid(request.state) else _TASK

    def legend(self, request: MinigridHintRequest) -> str | None:
        if request.options.encoding is not MinigridEncoding.ascii:
            return None
        return FULL_GRID_LEGEND if is_full_grid(request.state) else ASCII_LEGEND

    def encode(self, request: MinigridHintRequest) -> str:
        encoding = request.options.encoding
        state = request.state if encoding is MinigridEncoding.ascii else egocentric(request.state)
        return _ENCODERS[encoding](state, request.goal)

    def answer_format(self, request: MinigridHintRequest, answers: Sequence[str]) -> str:
        kind = _ANSWER_KIND[request.options.abstraction]
        return f"one {kind} from this list: {', '.join(answers)}"

    def cot_steps(self, request: MinigridHintRequest) -> str:
        return (
            "where is the target relative to the agent, what is in the way, what should happen next"
        )

    def candidates(self, request: MinigridHintRequest) -> list[str]:
        return candidates(_turned(request))

    def normalise(self, request: MinigridHintRequest, answer: str) -> str:
        text = super().normalise(request, answer)
        if request.options.abstraction is MinigridAbstraction.primitive:
            # Small models bracket a bare action name ("[forward]"); no action has brackets.
            return text.strip(_BRACKETS)
        return text.replace(" (", "(")

    def to_action(self, request: MinigridHintRequest, answer: str) -> str | None:
        return to_action(_turned(request), answer)

    def mock_rule(self, request: MinigridHintRequest) -> str:
        return mock_rule(_turned(request))

    def examples(self) -> Sequence[MinigridHintRequest]:
        return _examples()

    def picture(self, request: MinigridHintRequest) -> str:
        return draw(request.state)


DOMAIN = MinigridDomain()
