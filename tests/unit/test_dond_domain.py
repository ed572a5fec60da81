"""The DoND domain on the wire, on the server and in the trainer's observation."""

from __future__ import annotations

import copy
import doctest
import json
from types import ModuleType
from typing import Any

import msgspec
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

import hint_server.domains.dond
import rl_trainer.domains.dond
from hint_server.backends import BackendAnswer
from hint_server.domains.dond import DOMAIN, mock_rule, read_answer
from hint_server.errors import validation_error
from hint_server.parsing import parse_answer
from hint_server.prompts import render
from hintrl_schemas import DOMAINS, HintBatchRequest
from hintrl_schemas.domains import WireRequest
from hintrl_schemas.domains.dond import (
    ACTIONS,
    EXAMPLE_REQUEST,
    Act,
    DondHintRequest,
    action_index,
    legal_actions,
)
from rl_trainer.domains.dond import StructuredHints, features_extractor, make_env, state_of
from rl_trainer.domains.dond.dataset import state_json
from rl_trainer.domains.dond.env import OBSERVATION_SIZE
from rl_trainer.domains.dond.scenarios import value_vectors

SPEC = DOMAINS["dond"]


@pytest.mark.parametrize(
    "module", [hint_server.domains.dond, rl_trainer.domains.dond], ids=lambda m: m.__name__
)
def test_docstring_examples(module: ModuleType) -> None:
    result = doctest.testmod(module)
    assert result.attempted > 0
    assert result.failed == 0


def request(**state: Any) -> dict[str, Any]:
    body = copy.deepcopy(EXAMPLE_REQUEST)
    body["state"].update(state)
    return body


@pytest.mark.parametrize(
    ("body", "param"),
    [
        (request(counts=[1, 5, 3]), "state.counts[1]"),
        (request(counts=[0, 2, 3]), "state.counts[0]"),
        (request(counts=[4, 4, 4]), "state.counts"),
        (request(my_values=[4, 0, 3]), "state.my_values"),
        (request(my_values=[-1, 1, 3]), "state.my_values[0]"),
        (request(partner_offer=[2, 0, 0]), "state.partner_offer"),
        (request(my_last_offer=[1, 3, 0]), "state.my_last_offer"),
        (request(partner_last_act="OFFER"), "state.partner_last_act"),
        (request(turns_remaining=0), "state.turns_remaining"),
        (request(partner_offer=None), "state"),
        ({**EXAMPLE_REQUEST, "history": ["PROPOSE(9,9,9)"]}, "history[0]"),
    ],
)
def test_bad_state_is_a_422_naming_the_field(body: dict[str, Any], param: str) -> None:
    with pytest.raises(ValidationError) as info:
        HintBatchRequest.model_validate({"requests": [body]})
    assert validation_error(info.value.errors()).param == f"requests[0].{param}"


def test_the_wire_decoder_refuses_what_its_structs_can_see() -> None:
    for body in (request(counts=[1, 5, 3]), request(partner_last_act="OFFER")):
        with pytest.raises(msgspec.ValidationError):
            msgspec.json.decode(json.dumps(body), type=WireRequest)


def parsed(answer: str, **state: Any) -> int | None:
    r = DondHintRequest.model_validate(request(**state))
    proposal = parse_answer(SPEC, r, BackendAnswer(answer))
    return None if proposal is None else proposal.action


@pytest.mark.parametrize(
    ("answer", "action"),
    [
        ('{"act_type": "PROPOSE", "oA": [1, 0, 3], "confidence": 0.8}', "PROPOSE(1,0,3)"),
        ('{"act_type": 0, "oA": [1, 0, 3], "confidence": 1}', "PROPOSE(1,0,3)"),
        ('Answer: {"act_type":"agree","oA":[0,0,0],"confidence":0.5}', "AGREE"),
        ('{"act_type": "END", "oA": [0, 0, 0]}', "END"),
        ('{"act_type": 3, "oA": [1, 1, 1], "confidence": 0.2}', "DISAGREE"),
    ],
)
def test_a_legal_json_answer_is_its_action(answer: str, action: str) -> None:
    assert parsed(answer) == ACTIONS.index(action)


@pytest.mark.parametrize(
    "answer",
    [
        '{"act_type": "PROPOSE", "oA": [2, 0, 0], "confidence": 0.9}',  # one book only
        '{"act_type": "INSIST", "oA": [0, 0, 0], "confidence": 0.9}',  # nothing to repeat
        '{"act_type": "OFFER", "oA": [1, 0, 0], "confidence": 0.9}',
        '{"act_type": 7, "oA": [1, 0, 0]}',
        '{"act_type": "PROPOSE", "oA": [1, 0], "confidence": 0.9}',
        '{"act_type": "PROPOSE", "oA": [1, 0, 1.5]}',
        '{"act_type": "PROPOSE", "oA": [1, 0, 1], "confidence": 1.5}',
        '{"act_type": "PROPOSE", "oA": [1, 0, 1], "why": "it is fair"}',
        '{"act_type": "PROPOSE", "oA": [1, 0, 1]',
        "PROPOSE(1,0,1)",
        "I would agree",
        "",
    ],
)
def test_anything_else_is_no_proposal(answer: str) -> None:
    assert parsed(answer) is None


@pytest.mark.parametrize(
    ("answer", "distribution", "confidence"),
    [
        ('{"act_type": "PROPOSE", "oA": [1, 0, 3], "confidence": 0.7}', None, 0.7),
        ('Answer: {"act_type":"agree","oA":[0,0,0],"confidence":0}', None, 0.0),
        ('{"act_type": "END", "oA": [0, 0, 0]}', None, None),  # the trainer shows 1
        ('{"act_type": "END", "oA": [0, 0, 0], "confidence": 0.9}', {"END": 0.25}, 0.25),
    ],
)
def test_the_hint_keeps_the_confidence_the_answer_gives(
    answer: str, distribution: dict[str, float] | None, confidence: float | None
) -> None:
    r = DondHintRequest.model_validate(request())
    proposal = parse_answer(SPEC, r, BackendAnswer(answer, distribution=distribution))
    assert proposal is not None
    assert proposal.confidence == confidence


def test_agree_is_refused_without_an_offer_on_the_table() -> None:
    answer = '{"act_type": "AGREE", "oA": [0, 0, 0], "confidence": 0.9}'
    assert parsed(answer, partner_last_act=None, partner_offer=None) is None


def test_the_candidates_are_the_legal_actions() -> None:
    r = DondHintRequest.model_validate(request(my_last_offer=[1, 0, 3]))
    candidates = DOMAIN.candidates(r)
    actions = [DOMAIN.to_action(r, c) for c in candidates]
    state = r.state.negotiation()
    assert [ACTIONS.index(a) for a in actions if a] == legal_actions(state)
    assert len(candidates) == 2 * 3 * 4 + 4  # the proposals, INSIST, AGREE, DISAGREE, END
    assert all(json.loads(c)["act_type"] in Act.__members__ for c in candidates)


def test_the_mock_agrees_insists_and_ends_by_its_rule() -> None:
    def act(**state: Any) -> int | None:
        r = DondHintRequest.model_validate(request(**state))
        return read_answer(r.state.negotiation(), mock_rule(r))

    # Everything offered: agree.
    assert act(partner_offer=[1, 2, 3]) == action_index(Act.AGREE)
    # Asked the same as last time: insist.
    assert act(my_last_offer=[1, 0, 2]) == action_index(Act.INSIST)
    # The last turn: no proposal can be answered, so take an offer worth something, or end.
    assert act(turns_remaining=1) == action_index(Act.AGREE)
    assert act(turns_remaining=1, partner_offer=[0, 2, 0]) == action_index(Act.END)


# The trainer's side ---------------------------------------------------------------------------


def test_state_of_is_the_env_state_on_the_wire() -> None:
    env = make_env("DoND-random-v0", oracle=True)
    obs, info = env.reset(seed=1)
    for _ in range(4):
        state = state_of({k: v[None] for k, v in obs.items()}, 0)
        assert state == state_json(info["state"])
        DondHintRequest.model_validate({"domain": "dond", "state": state})
        obs, _, terminated, _, info = env.step(info["oracle_action"])
        if terminated:
            obs, info = env.reset()


def test_structured_hint_features_and_an_illegal_one_as_none() -> None:
    import torch
    from gymnasium import spaces

    encoder = StructuredHints(ACTIONS)
    shown = [
        action_index(Act.PROPOSE, (1, 0, 2)),
        action_index(Act.AGREE),
        None,
        action_index(Act.PROPOSE, (2, 0, 0)),  # more books than there are
    ]
    hint = encoder.encode(shown)
    assert hint.tolist()[1] == [0, 0, 1, 0, 0, 0, 0, 0, 1]
    assert not hint[2].any()
    space = spaces.Dict(
        {
            "negotiation": spaces.Box(0.0, 1.0, (OBSERVATION_SIZE,), np.float32),
            "hint": encoder.space,
            "hint_available": spaces.Box(0.0, 1.0, (1,), np.float32),
        }
    )
    features = features_extractor()(space)
    assert features.features_dim == 22 + 10
    negotiation = np.zeros((4, OBSERVATION_SIZE), dtype=np.float32)
    negotiation[:, 0:3] = np.array([1, 2, 3]) / 4  # counts (1, 2, 3)
    out = features(
        {
            "negotiation": torch.as_tensor(negotiation),
            "hint": torch.as_tensor(hint),
            "hint_available": torch.tensor([[1.0], [1.0], [0.0], [1.0]]),
        }
    )
    hints = out[:, OBSERVATION_SIZE:].numpy()
    assert np.allclose(hints[0], [1, 0, 0, 0, 0, 1, 0, 2 / 3, 1, 1])  # ÷ the counts
    assert np.allclose(hints[1], [0, 0, 1, 0, 0, 0, 0, 0, 1, 1])
    assert not hints[2].any()
    assert not hints[3].any()


@st.composite
def dond_states(draw: st.DrawFn) -> dict[str, Any]:
    counts = draw(st.tuples(*[st.integers(1, 4)] * 3).filter(lambda c: 5 <= sum(c) <= 7))
    values = draw(st.sampled_from(value_vectors(counts)))

    def allocation() -> st.SearchStrategy[list[int]]:
        return st.tuples(*[st.integers(0, c) for c in counts]).map(list)

    act = draw(st.sampled_from([None, *(a.value for a in Act)]))
    offer = draw(allocation() if act in ("PROPOSE", "INSIST") else st.none() | allocation())
    return {
        "counts": list(counts),
        "my_values": list(values),
        "partner_last_act": act,
        "partner_offer": offer,
        "my_last_offer": draw(st.none() | allocation()),
        "turns_remaining": draw(st.integers(1, 10)),
    }


@given(state=dond_states(), encoding=st.sampled_from(["fields", "natural"]))
@settings(max_examples=100, deadline=None)
def test_any_valid_state_renders_and_the_mock_answers_a_legal_action(
    state: dict[str, Any], encoding: str
) -> None:
    r = DondHintRequest.model_validate(
        {"domain": "dond", "state": state, "options": {"encoding": encoding}}
    )
    prompt = render(SPEC, r)
    assert "COUNTS" in prompt.suffix or "On the table" in prompt.suffix
    proposal = parse_answer(SPEC, r, BackendAnswer(mock_rule(r)))
    assert proposal is not None
    assert proposal.action in legal_actions(r.state.negotiation())
    assert len(prompt.allowed_answers) == len(legal_actions(r.state.negotiation()))


async def test_the_hint_carries_the_structured_proposal_fresh_and_cached(
    make_client: Any,
) -> None:
    from hint_server.settings import Settings
    from hintrl_schemas.domains.minigrid import EXAMPLE_REQUEST as MINIGRID_EXAMPLE

    async with make_client(Settings(backend="mock")) as client:
        fresh = (await client.post("/v1/hint", json=EXAMPLE_REQUEST)).json()
        cached = (await client.post("/v1/hint", json=EXAMPLE_REQUEST)).json()
        other = (await client.post("/v1/hint", json=MINIGRID_EXAMPLE)).json()
    assert (fresh["source"], cached["source"]) == ("mock", "cache")
    for hint in (fresh, cached):
        assert hint["action_name"] == "PROPOSE(1,0,2)"
        assert hint["proposal"] == {"act_type": "PROPOSE", "oA": [1, 0, 2]}
    # Additive: a domain without a structured form answers null, and the rest is unchanged.
    assert other["proposal"] is None
    assert other["available"]
    assert other["action_name"]
