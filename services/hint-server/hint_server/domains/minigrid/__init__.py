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

from collections.abc import Sequence
from functools import cache
from typing import TYPE_CHECKING

from hint_server.domains.base import ServerDomain
from hint_server.domains.minigrid.answers import candidates, mock_rule, to_action
from hint_server.domains.minigrid.encoders import ASCII_LEGEND, ENCODERS, FULL_GRID_LEGEND
from hint_server.domains.minigrid.features import features
from hint_server.domains.minigrid.picture import draw
from hint_server.domains.minigrid.rule import turned
from hintrl_schemas.domains.minigrid import (
    EXAMPLE_REQUEST,
    MinigridAbstraction,
    MinigridEncoding,
    MinigridHintRequest,
    egocentric,
    is_full_grid,
)

if TYPE_CHECKING:
    import numpy as np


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
        return ENCODERS[encoding](state, request.goal)

    def answer_format(self, request: MinigridHintRequest, answers: Sequence[str]) -> str:
        kind = _ANSWER_KIND[request.options.abstraction]
        return f"one {kind} from this list: {', '.join(answers)}"

    def cot_steps(self, request: MinigridHintRequest) -> str:
        return (
            "where is the target relative to the agent, what is in the way, what should happen next"
        )

    def candidates(self, request: MinigridHintRequest) -> list[str]:
        return candidates(turned(request))

    def normalise(self, request: MinigridHintRequest, answer: str) -> str:
        text = super().normalise(request, answer)
        if request.options.abstraction is MinigridAbstraction.primitive:
            # Small models bracket a bare action name ("[forward]"); no action has brackets.
            return text.strip(_BRACKETS)
        return text.replace(" (", "(")

    def to_action(self, request: MinigridHintRequest, answer: str) -> str | None:
        return to_action(turned(request), answer)

    def mock_rule(self, request: MinigridHintRequest) -> str:
        return mock_rule(turned(request))

    def examples(self) -> Sequence[MinigridHintRequest]:
        return _examples()

    def student_features(self, request: MinigridHintRequest) -> np.ndarray:
        return features(request)

    def picture(self, request: MinigridHintRequest) -> str:
        return draw(request.state)


DOMAIN = MinigridDomain()


__all__ = ["DOMAIN", "MinigridDomain", "candidates", "draw", "mock_rule", "to_action"]
