"""One suite over every registered domain: what the core relies on a domain to do.

A new domain passes this suite before anything else is written for it; its own tests (its
state's validation, its mock's rule) live beside the domain's other tests.
"""

from __future__ import annotations

import itertools
import json
from typing import Any

import msgspec
import pytest
from pydantic import TypeAdapter, ValidationError

from hint_server.backends import BackendAnswer
from hint_server.domains import SERVER_DOMAINS
from hint_server.errors import validation_error
from hint_server.parsing import parse_answer
from hint_server.prompts import ANSWER_LEAD, render
from hintrl_schemas import DOMAINS, DomainSpec, HintBatchRequest, HintRequest, cache_key
from hintrl_schemas.base import HintRequestBase
from hintrl_schemas.domains import WireRequest

single = TypeAdapter(HintRequest)
CONTEXT: dict[str, Any] = {"model_id": "m", "template_version": "t", "decoding": {}}
NAMES = sorted(DOMAINS)


def variants(spec: DomainSpec) -> list[dict[str, Any]]:
    """Every combination of the domain's advertised options, as a client writes them."""
    choices = spec.option_choices()
    return [
        {
            name: value.value if hasattr(value, "value") else value
            for name, value in zip(choices, combo, strict=True)
        }
        for combo in itertools.product(*choices.values())
    ]


def states(spec: DomainSpec) -> list[dict[str, Any]]:
    """The domain's example and its few-shot examples, as request bodies."""
    bodies = [json.loads(json.dumps(spec.example))]
    for example in SERVER_DOMAINS[spec.name].examples():
        bodies.append(json.loads(example.model_dump_json()))
    return bodies


def cases() -> list[tuple[str, int, dict[str, Any]]]:
    return [
        (name, i, options)
        for name in NAMES
        for i in range(len(states(DOMAINS[name])))
        for options in variants(DOMAINS[name])
    ]


def request_of(name: str, i: int, options: dict[str, Any]) -> HintRequestBase:
    body = {**states(DOMAINS[name])[i], "options": options}
    request: HintRequestBase = single.validate_python(body)
    return request


@pytest.mark.parametrize("name", NAMES)
def test_both_sides_register_the_domain_and_its_example_validates(name: str) -> None:
    spec = DOMAINS[name]
    assert name in SERVER_DOMAINS
    assert SERVER_DOMAINS[name].rule_version
    request = single.validate_python(spec.example)
    assert request.domain == name
    assert isinstance(request, spec.request_model)
    assert len(variants(spec)) >= 1
    assert spec.encodings
    assert spec.abstractions


@pytest.mark.parametrize(("name", "state", "options"), cases())
def test_every_variant_renders_and_the_mock_answers_an_allowed_candidate(
    name: str, state: int, options: dict[str, Any]
) -> None:
    spec, domain = DOMAINS[name], SERVER_DOMAINS[name]
    request = request_of(name, state, options)
    prompt = render(spec, request)
    assert prompt.text == prompt.prefix + prompt.suffix
    assert prompt.allowed_answers
    assert "State:" in prompt.suffix
    assert ANSWER_LEAD in prompt.suffix
    # The prefix is static: the same for another state with the same options.
    other = request_of(name, (state + 1) % len(states(spec)), options)
    assert render(spec, other).prefix == prompt.prefix

    answer = domain.mock_rule(request)
    allowed = {domain.normalise(request, c) for c in prompt.allowed_answers}
    assert domain.normalise(request, answer) in allowed
    proposal = parse_answer(spec, request, BackendAnswer(answer))
    assert proposal is not None, answer
    assert spec.actions[proposal.action] == proposal.action_name


@pytest.mark.parametrize(("name", "state", "options"), cases())
def test_every_candidate_maps_to_an_action_or_is_refused(
    name: str, state: int, options: dict[str, Any]
) -> None:
    spec, domain = DOMAINS[name], SERVER_DOMAINS[name]
    request = request_of(name, state, options)
    mapped = [domain.to_action(request, c) for c in domain.candidates(request)]
    assert all(action is None or action in spec.actions for action in mapped)
    assert any(action is not None for action in mapped)


@pytest.mark.parametrize(
    ("name", "state"), [(n, i) for n in NAMES for i in range(len(states(DOMAINS[n])))]
)
def test_with_the_default_options_every_candidate_is_an_action(name: str, state: int) -> None:
    spec, domain = DOMAINS[name], SERVER_DOMAINS[name]
    body = states(spec)[state]
    body.pop("options", None)
    request = single.validate_python(body)
    assert request.options == spec.options_model.model_validate({})
    for candidate in domain.candidates(request):
        assert domain.to_action(request, candidate) in spec.actions, candidate


@pytest.mark.parametrize(("name", "state", "options"), cases())
def test_the_wire_decoder_and_pydantic_give_the_same_key(
    name: str, state: int, options: dict[str, Any]
) -> None:
    body = {**states(DOMAINS[name])[state], "options": options}
    for text in (json.dumps(body), json.dumps(body, indent=2)):
        wire = msgspec.json.decode(text, type=WireRequest)
        assert cache_key(wire, **CONTEXT) == cache_key(single.validate_json(text), **CONTEXT)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("option", ["encoding", "abstraction", "prompting"])
def test_an_option_the_domain_does_not_offer_is_a_422_naming_it(name: str, option: str) -> None:
    body = {**DOMAINS[name].example, "options": {option: "no-such-value"}}
    with pytest.raises(ValidationError) as info:
        HintBatchRequest.model_validate({"requests": [body]})
    error = validation_error(info.value.errors())
    assert error.param == f"requests[0].options.{option}"
    with pytest.raises(msgspec.ValidationError):
        msgspec.json.decode(json.dumps(body), type=WireRequest)
