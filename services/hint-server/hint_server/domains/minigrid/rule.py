"""Minigrid's step rule: what the agent does next toward a target (turn toward it and walk
to it when it is in view, act on it when it is directly ahead, else explore), and the part
of the mission to do now."""

from __future__ import annotations

import re

from hintrl_schemas.domains.minigrid import (
    COLORS,
    OBJECTS,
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

# The step rule ----------------------------------------------------------------------------

_PASSABLE = {"empty", "floor", "goal"}
_ACT_ON = {"goto": "done", "open": "toggle", "pickup": "pickup"}
PICKABLE = {"key", "ball", "box"}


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


def in_view(state: MinigridState, target: Target) -> bool:
    return any(_matches(target, seen) for seen in visible_objects(state))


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


def target_name(target: Target) -> str:
    return " ".join(p for p in (target.color, target.kind) if p)


def turned(request: MinigridHintRequest) -> MinigridHintRequest:
    """The request with a full grid turned as a view is (the rule reads views)."""
    if not is_full_grid(request.state):
        return request
    return request.model_copy(update={"state": egocentric(request.state)})
