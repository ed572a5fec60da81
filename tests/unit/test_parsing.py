from __future__ import annotations

import pytest

from hint_server.backends import BackendAnswer
from hint_server.parsing import parse_answer
from hintrl_schemas import DOMAINS

spec = DOMAINS["minigrid"]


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
    proposal = parse_answer(spec, BackendAnswer(text))
    assert proposal is not None
    assert proposal.action == action
    assert proposal.action_name == spec.actions[action]


@pytest.mark.parametrize(
    "text", ["", "   ", "go forward", "forward left", "2", "jump", "Answer:", "forward\nmaybe"]
)
def test_anything_else_is_not_an_action(text: str) -> None:
    assert parse_answer(spec, BackendAnswer(text)) is None


def test_a_distribution_gives_the_confidence() -> None:
    proposal = parse_answer(spec, BackendAnswer("left", {"left": 0.7, "right": 0.3}))
    assert proposal is not None
    assert proposal.confidence == pytest.approx(0.7)


@pytest.mark.parametrize(
    "distribution", [{"fly": 1.0}, {"left": float("nan")}, {"left": -0.1}, {"left": "high"}]
)
def test_a_bad_distribution_makes_the_answer_invalid(distribution: dict[str, object]) -> None:
    assert parse_answer(spec, BackendAnswer("left", distribution)) is None  # type: ignore[arg-type]
