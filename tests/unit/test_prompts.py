from __future__ import annotations

import itertools

import pytest
from pydantic import TypeAdapter

from hint_server.prompts import render, template_version
from hintrl_schemas import DOMAINS, HintRequest, Prompting
from hintrl_schemas.domains.minigrid import MinigridAbstraction as Abstraction
from hintrl_schemas.domains.minigrid import MinigridEncoding as Encoding
from tests.helpers import minigrid_request

single = TypeAdapter(HintRequest)
spec = DOMAINS["minigrid"]


@pytest.mark.parametrize(
    ("encoding", "prompting", "abstraction"),
    list(itertools.product(Encoding, Prompting, Abstraction)),
)
def test_every_variant_renders_in_the_papers_order(
    encoding: Encoding, prompting: Prompting, abstraction: Abstraction
) -> None:
    options = {"encoding": encoding, "prompting": prompting, "abstraction": abstraction}
    prompt = render(spec, single.validate_python(minigrid_request(options=options)))
    text = prompt.text
    assert prompt.template_version == template_version(spec)
    assert text == prompt.prefix + prompt.suffix
    assert "Goal:" not in prompt.prefix.split("Example")[0]  # the prefix holds no state
    positions = [
        text.rindex(s)
        for s in (
            "Goal: go to the red ball",
            "State:",
            "Recent actions (oldest first): left, forward",
        )
    ]
    assert positions == sorted(positions)
    assert text.index("You guide an agent") == 0
    assert ", ".join(prompt.allowed_answers) in text
    if abstraction is Abstraction.primitive:
        assert prompt.allowed_answers == spec.actions
    else:
        # The ball is in view: the allowed subgoals or instructions name it.
        assert any("red ball" in answer for answer in prompt.allowed_answers)
    assert ("\nAnswer: " in text) == (prompting is Prompting.few_shot)
    assert text.endswith("Answer:") == (prompting is not Prompting.cot)


def test_requests_with_the_same_options_share_the_prefix() -> None:
    options = {"prompting": "few_shot"}
    a = render(spec, single.validate_python(minigrid_request(options=options)))
    b = render(spec, single.validate_python(minigrid_request(options=options, goal="open a door")))
    assert a.prefix == b.prefix
    assert a.suffix != b.suffix
    zero_shot = render(spec, single.validate_python(minigrid_request()))
    assert zero_shot.prefix != a.prefix


def test_few_shot_examples_answer_in_the_requests_abstraction() -> None:
    options = {"prompting": "few_shot", "abstraction": "subgoal"}
    prompt = render(spec, single.validate_python(minigrid_request(options=options)))
    assert "Answer: GoTo(red ball)" in prompt.prefix
    assert "Answer: Open(blue door)" in prompt.prefix


def test_the_ascii_grid_shows_the_agent_and_the_ball() -> None:
    text = render(spec, single.validate_python(minigrid_request())).text
    grid = text.split("State:\n")[1].splitlines()
    assert grid[4].split()[2] == "Br"  # red ball at x=2, y=4
    assert grid[6].split()[3] == "^^"  # the agent at (3, 6)
    assert "Legend:" in text


def test_the_other_encodings_describe_the_ball_relative_to_the_agent() -> None:
    for encoding, expected in [
        (Encoding.natural, "red ball (2 ahead and 1 to the left)"),
        (Encoding.relative, "Red ball: 2 ahead and 1 to the left"),
        (Encoding.tuples, "(red ball, (2, 4))"),
    ]:
        request = single.validate_python(minigrid_request(options={"encoding": encoding}))
        assert expected in render(spec, request).text
