"""Minigrid on the server: the prompt's wording, the answers each abstraction allows, their
mapping to a primitive action, and the mock backend's rule.

A subgoal (``GoTo(red key)``, ``Pickup(red key)``, ``Open(blue door)``, ``Drop()``,
``Explore()``) or an instruction (``go to the red key``) becomes a primitive action by one
deterministic step rule: turn toward the object and walk to it when it is in view, act on it
when it is directly ahead, and otherwise explore (forward while the way is free, else turn
right). The mock backend applies the same rule to the mission.

>>> from hintrl_schemas.protocol import EXAMPLE_REQUEST
>>> from hintrl_schemas.domains.minigrid import MinigridHintRequest
>>> request = MinigridHintRequest.model_validate(EXAMPLE_REQUEST)
>>> mock_rule(request)
'forward'
>>> from hintrl_schemas import HintOptions
>>> subgoal = request.model_copy(update={"options": HintOptions(abstraction="subgoal")})
>>> mock_rule(subgoal), to_action(subgoal, "Pickup(red ball)")
('GoTo(red ball)', 'forward')
>>> to_action(subgoal, "GoTo(purple box)") is None  # nothing of the kind in view
True
"""

from __future__ import annotations

import re
from functools import cache

from hint_server.domains.base import ServerDomain
from hintrl_schemas import Abstraction, Encoding
from hintrl_schemas.domains.minigrid import (
    ACTIONS,
    ASCII_LEGEND,
    COLORS,
    OBJECTS,
    MinigridHintRequest,
    MinigridState,
    SeenObject,
    Target,
    agent_cell,
    carried,
    parse_mission,
    visible_objects,
)
from hintrl_schemas.protocol import EXAMPLE_REQUEST

_PASSABLE = {"empty", "floor", "goal"}
_ACT_ON = {"goto": "done", "open": "toggle", "pickup": "pickup", "put": "drop"}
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
    """The next primitive action toward ``target``; exploration when it is not in view."""
    if target is None:
        return explore(state)
    ax, ay = agent_cell(state)
    for seen in visible_objects(state):
        if not _matches(target, seen):
            continue
        ahead, side = ay - seen.y, seen.x - ax
        if side == 0 and ahead == 1:
            return _ACT_ON[target.verb]
        if ahead == 0:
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
_PHRASES: dict[Abstraction, dict[str, str]] = {
    Abstraction.subgoal: {
        "goto": "GoTo({})",
        "pickup": "Pickup({})",
        "open": "Open({})",
        "drop": "Drop()",
        "explore": "Explore()",
    },
    Abstraction.instruction: {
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
    if abstraction is Abstraction.primitive:
        return list(ACTIONS)
    return _allowed(request.state, _PHRASES[abstraction])


def _in_view(state: MinigridState, target: Target) -> bool:
    return any(_matches(target, seen) for seen in visible_objects(state))


def to_action(request: MinigridHintRequest, answer: str) -> str | None:
    """The primitive action an answer means in this state; None when it names nothing here."""
    text = " ".join(answer.strip().lower().split())
    state = request.state
    abstraction = request.options.abstraction
    if abstraction is Abstraction.primitive:
        return text if text in ACTIONS else None
    if abstraction is Abstraction.subgoal:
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


def mock_rule(request: MinigridHintRequest) -> str:
    """The mission's next step, said in the request's abstraction."""
    target = parse_mission(request.goal)
    abstraction = request.options.abstraction
    if abstraction is Abstraction.primitive:
        return step_toward(request.state, target)
    phrases = _PHRASES[abstraction]
    if target is None or not _in_view(request.state, target):
        return phrases["explore"]
    name = " ".join(p for p in (target.color, target.kind) if p)
    # "put X next to Y" starts by going to X.
    return phrases["goto" if target.verb == "put" else target.verb].format(name)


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


DOMAIN = ServerDomain(
    name="minigrid",
    task=(
        "You guide an agent in a Minigrid/BabyAI grid world. The agent sees a square view in "
        "front of it. left and right turn in place; forward moves one cell ahead if it is "
        "free; pickup picks up the object in front; drop drops what is carried; toggle opens "
        "or closes the door in front; done ends the episode. A 'go to' task is done when the "
        "object is directly in front of the agent."
    ),
    legends={Encoding.ascii: ASCII_LEGEND},
    mock_rule=mock_rule,
    candidates=candidates,
    to_action=to_action,
    examples=_examples,
)
