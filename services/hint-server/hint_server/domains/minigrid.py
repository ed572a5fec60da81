"""Minigrid on the server: the prompt's wording and the mock backend's rule.

The rule turns toward the mission's object and walks to it when it is in view, acts on it
when it is directly ahead, and otherwise explores (forward while the way is free, else turn
right).

>>> from hintrl_schemas.protocol import EXAMPLE_REQUEST
>>> from hintrl_schemas.domains.minigrid import MinigridHintRequest
>>> mock_rule(MinigridHintRequest.model_validate(EXAMPLE_REQUEST))
'forward'
"""

from __future__ import annotations

from functools import cache

from hint_server.domains.base import ServerDomain, WorkedExample
from hintrl_schemas import Encoding
from hintrl_schemas.domains.minigrid import (
    ASCII_LEGEND,
    OBJECTS,
    MinigridHintRequest,
    MinigridState,
    agent_cell,
    parse_mission,
    visible_objects,
)
from hintrl_schemas.protocol import EXAMPLE_REQUEST

_PASSABLE = {"empty", "floor", "goal"}
_ACT_ON = {"goto": "done", "open": "toggle", "pickup": "pickup", "put": "drop"}


def _front_is_free(state: MinigridState) -> bool:
    ax, ay = agent_cell(state)
    obj, _, door_state = state.image[ax][ay - 1]
    kind = OBJECTS[obj]
    return kind in _PASSABLE or (kind == "door" and door_state == 0)


def mock_rule(request: MinigridHintRequest) -> str:
    state = request.state
    target = parse_mission(request.goal)
    if target is not None:
        ax, ay = agent_cell(state)
        for seen in visible_objects(state):
            if target.kind not in ("object", seen.kind):
                continue
            if target.color is not None and seen.color != target.color:
                continue
            ahead, side = ay - seen.y, seen.x - ax
            if side == 0 and ahead == 1:
                return _ACT_ON[target.verb]
            if ahead == 0:
                return "left" if side < 0 else "right"
            if _front_is_free(state):
                return "forward"
            return "left" if side < 0 else "right"
    return "forward" if _front_is_free(state) else "right"


@cache
def _examples() -> tuple[WorkedExample, ...]:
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
    return tuple(WorkedExample(r, mock_rule(r)) for r in (near, door))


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
    examples=_examples,
)
