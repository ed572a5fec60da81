from __future__ import annotations

import pytest
from pydantic import TypeAdapter

from hint_server.backends import BackendAnswer
from hint_server.parsing import parse_answer
from hint_server.prompts import render
from hintrl_schemas import DOMAINS, HintRequest
from tests.helpers import minigrid_request

spec = DOMAINS["minigrid"]
single = TypeAdapter(HintRequest)
# A red ball two ahead and one to the left; the agent carries nothing.
primitive = single.validate_python(minigrid_request())
subgoal = single.validate_python(minigrid_request(options={"abstraction": "subgoal"}))
instruction = single.validate_python(minigrid_request(options={"abstraction": "instruction"}))


@pytest.mark.parametrize(
    ("text", "action"),
    [
        ("forward", 2),
        ("  Forward.\n", 2),
        ("`toggle`", 5),
        ('"left"', 0),
        ("The key is ahead.\nAnswer: pickup", 3),
        ("reasoning...\n\nANSWER:   done", 6),
    ],
)
def test_allowed_actions_are_recognised(text: str, action: int) -> None:
    proposal = parse_answer(spec, primitive, BackendAnswer(text))
    assert proposal is not None
    assert proposal.action == action
    assert proposal.action_name == spec.actions[action]


@pytest.mark.parametrize(
    "text", ["", "   ", "go forward", "forward left", "2", "jump", "Answer:", "forward\nmaybe"]
)
def test_anything_else_is_not_an_action(text: str) -> None:
    assert parse_answer(spec, primitive, BackendAnswer(text)) is None


def test_a_distribution_gives_the_confidence() -> None:
    proposal = parse_answer(spec, primitive, BackendAnswer("left", {"left": 0.7, "right": 0.3}))
    assert proposal is not None
    assert proposal.confidence == pytest.approx(0.7)


@pytest.mark.parametrize(
    "distribution", [{"fly": 1.0}, {"left": float("nan")}, {"left": -0.1}, {"left": "high"}]
)
def test_a_bad_distribution_makes_the_answer_invalid(distribution: dict[str, object]) -> None:
    assert parse_answer(spec, primitive, BackendAnswer("left", distribution)) is None  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("request_", "text", "action"),
    [
        (subgoal, "GoTo(red ball)", "forward"),
        (subgoal, "Answer: pickup(Red Ball)", "forward"),
        (subgoal, "Explore()", "forward"),
        (instruction, "go to the red ball", "forward"),
        (instruction, "Answer: pick up the red ball.", "forward"),
    ],
)
def test_subgoals_and_instructions_map_to_the_next_primitive_action(
    request_: HintRequest, text: str, action: str
) -> None:
    proposal = parse_answer(spec, request_, BackendAnswer(text))
    assert proposal is not None
    assert proposal.action_name == action


@pytest.mark.parametrize(
    ("request_", "text"),
    [
        (subgoal, "GoTo(blue key)"),  # not in view
        (subgoal, "Fly(red ball)"),
        (subgoal, "forward"),  # a primitive is not a subgoal
        (instruction, "dance"),
        (primitive, "GoTo(red ball)"),
    ],
)
def test_answers_outside_the_abstraction_are_not_actions(request_: HintRequest, text: str) -> None:
    assert parse_answer(spec, request_, BackendAnswer(text)) is None


def test_the_mapping_follows_the_state() -> None:
    image = [[[1, 0, 0] for _ in range(7)] for _ in range(7)]
    image[3][5] = [6, 0, 0]  # the red ball right in front
    ahead = single.validate_python(
        minigrid_request(state={"image": image, "direction": 0}, options={"abstraction": "subgoal"})
    )
    assert parse_answer(spec, ahead, BackendAnswer("Pickup(red ball)")).action_name == "pickup"  # type: ignore[union-attr]
    assert parse_answer(spec, ahead, BackendAnswer("GoTo(red ball)")).action_name == "done"  # type: ignore[union-attr]


@pytest.mark.parametrize(
    ("request_", "text"),
    [
        (subgoal, "Open(red ball)"),  # a ball is not opened
        (subgoal, "GoTo(the red ball)"),  # not how the allowed answer is written
        (subgoal, "Drop()"),  # the agent carries nothing
        (instruction, "dropping things is bad"),
        (instruction, "don't go to the red ball"),
        (instruction, "drop what you carry"),  # carrying nothing
    ],
)
def test_an_answer_outside_the_allowed_list_is_not_an_action(
    request_: HintRequest, text: str
) -> None:
    assert text not in render(spec, request_).allowed_answers
    assert parse_answer(spec, request_, BackendAnswer(text)) is None
