"""The answers each Minigrid abstraction allows (subgoals, instructions, actions), their
mapping to a primitive action by the step rule, and the mock backend's answer."""

from __future__ import annotations

import re

from hint_server.domains.minigrid.rule import (
    PICKABLE,
    current_step,
    explore,
    in_view,
    step_toward,
    target_name,
)
from hintrl_schemas.domains.minigrid import (
    ACTIONS,
    COLORS,
    MinigridAbstraction,
    MinigridHintRequest,
    MinigridState,
    SeenObject,
    Target,
    carried,
    parse_mission,
    visible_objects,
)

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
        if seen.kind in PICKABLE:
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
    return step_toward(state, target) if in_view(state, target) else None


def mock_rule(request: MinigridHintRequest) -> str:
    """The mission's next step, said in the request's abstraction."""
    target = current_step(request)
    step = step_toward(request.state, target)
    abstraction = request.options.abstraction
    if abstraction is MinigridAbstraction.primitive:
        return step
    phrases = _PHRASES[abstraction]
    if target is None or not in_view(request.state, target):
        return phrases["explore"]
    if target.verb == "put":
        return phrases["drop"] if step == "drop" else phrases["goto"].format(target_name(target))
    return phrases[target.verb].format(target_name(target))
