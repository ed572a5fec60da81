"""Deal-or-No-Deal on the server: the thesis's prompt, its strict single-line JSON answer,
the legal answers, their mapping to a flat action, and the mock's rule.

An answer is one JSON object, ``{"act_type": "PROPOSE", "oA": [1, 0, 3], "confidence": 0.9}``
(``act_type`` by name or by the thesis's index 0 to 4). It is admitted only when the act is
legal in the state and ``oA`` (the allocation for me) is within the counts; anything else is
not an allowed answer, so the parser makes it the neutral hint (``invalid_output``). For any
act but PROPOSE, ``oA`` does not change the action. The candidates — what a scoring backend
scores and a constrained decoder chooses from — are the legal actions, at most 129.

The mock's rule is the expert without the partner's values: it reckons a share's worth to
the partner by its number of items, asks for the most it can get while leaving the partner
at least half of the items, INSISTs when that is what it asked last time, and agrees to an
offer worth at least as much to it; at the last turn it takes any offer, or ends.

>>> from hintrl_schemas.domains.dond import EXAMPLE_REQUEST
>>> request = DondHintRequest.model_validate(EXAMPLE_REQUEST)
>>> mock_rule(request)  # the offer is worth 6 to me; keeping 3 of the 6 items gets 8
'{"act_type": "PROPOSE", "oA": [1, 0, 2], "confidence": 1.0}'
>>> to_action(request, '{"act_type": 0, "oA": [1, 0, 2], "confidence": 0.7}')
'PROPOSE(1,0,2)'
>>> to_action(request, '{"act_type": "PROPOSE", "oA": [2, 0, 0]}') is None  # one book only
True
>>> len(candidates(request))
27
"""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from hint_server import svg
from hint_server.domains.base import ServerDomain
from hintrl_schemas.domains.dond import (
    ACTIONS,
    ACTS,
    ITEMS,
    MAX_COUNT,
    MAX_TURNS,
    OFFER_ACTS,
    TOTAL_VALUE,
    Act,
    Allocation,
    DondEncoding,
    DondHintRequest,
    DondState,
    NegotiationState,
    action_index,
    allocations_within,
    decode_action,
    legal_actions,
    remainder,
    table_allocation,
    within,
    worth,
)

if TYPE_CHECKING:
    import numpy as np

PARTNER_SHARE = 0.5
"""The share of the items the mock leaves the partner, whose values it cannot see (of 0.4,
0.5, 0.55 and 0.6, the one whose acts agree most with the expert's on the dataset)."""

_KEYS = frozenset({"act_type", "oA", "confidence"})


def _answer(act: Act, allocation: Allocation, confidence: float | None = None) -> str:
    body: dict[str, Any] = {"act_type": act.value, "oA": list(allocation)}
    if confidence is not None:
        body["confidence"] = confidence
    return json.dumps(body)


def read_answer(state: NegotiationState, text: str) -> int | None:
    """The flat action a JSON answer means in ``state``; None unless it is one well-formed
    object with a legal act and an allocation within the counts."""
    try:
        body = json.loads(text)
    except ValueError:
        return None
    if not isinstance(body, dict) or not set(body) <= _KEYS or "act_type" not in body:
        return None
    raw_act, allocation = body["act_type"], body.get("oA", [0, 0, 0])
    if isinstance(raw_act, int) and not isinstance(raw_act, bool) and 0 <= raw_act < len(ACTS):
        act = ACTS[raw_act]
    elif isinstance(raw_act, str) and raw_act.strip().upper() in Act.__members__:
        act = Act(raw_act.strip().upper())
    else:
        return None
    if not (
        isinstance(allocation, list)
        and len(allocation) == len(ITEMS)
        and all(isinstance(n, int) and not isinstance(n, bool) for n in allocation)
        and within(allocation, state.counts)
    ):
        return None
    confidence = body.get("confidence", 1.0)
    if isinstance(confidence, bool) or not isinstance(confidence, int | float):
        return None
    if not (math.isfinite(confidence) and 0.0 <= confidence <= 1.0):
        return None
    b, h, k = allocation
    index = action_index(act, (b, h, k) if act is Act.PROPOSE else None)
    return index if index in legal_actions(state) else None


def stated_confidence(text: str) -> float | None:
    """The ``confidence`` an admitted answer gives, or None when it gives none."""
    body = json.loads(text)
    confidence = body.get("confidence") if isinstance(body, dict) else None
    return None if confidence is None else float(confidence)


def candidates(request: DondHintRequest) -> list[str]:
    """Every legal action as its JSON answer (without a confidence), in action order."""
    state = request.state.negotiation()
    out = []
    for index in legal_actions(state):
        out.append(_answer(decode_action(index)[0], table_allocation(state, index)))
    return out


def to_action(request: DondHintRequest, answer: str) -> str | None:
    index = read_answer(request.state.negotiation(), answer)
    return None if index is None else ACTIONS[index]


def _items(allocation: Sequence[int]) -> int:
    return sum(allocation)


def mock_rule(request: DondHintRequest) -> str:
    state = request.state.negotiation()
    counts, mine, t = state.counts, state.my_values, state.turns_remaining
    offer = state.partner_offer if state.partner_last_act in OFFER_ACTS else None
    if t < 2:
        # Nobody can answer a proposal any more: a deal now, or none.
        if offer is not None and worth(mine, offer) > 0:
            return _answer(Act.AGREE, offer, 1.0)
        return _answer(Act.END, (0, 0, 0), 1.0)
    total = _items(counts)
    fair = [
        a
        for a in allocations_within(counts)
        if _items(remainder(counts, a)) >= PARTNER_SHARE * total
    ]
    # The most for me; among equals, the fewest items kept (the likelier to be accepted).
    ask = max(fair, key=lambda a: (worth(mine, a), -_items(a), a))
    if offer is not None and worth(mine, offer) >= worth(mine, ask):
        return _answer(Act.AGREE, offer, 1.0)
    if state.my_last_offer == ask:
        return _answer(Act.INSIST, ask, 1.0)
    return _answer(Act.PROPOSE, ask, 1.0)


# The prompt ----------------------------------------------------------------------------------


def _csv(values: Sequence[int]) -> str:
    return ",".join(str(v) for v in values)


def encode_fields(state: NegotiationState) -> str:
    """The thesis's labelled fields, one per line."""
    offer = state.partner_offer
    lines = [
        f"COUNTS (book,hat,ball): {_csv(state.counts)}",
        f"MY_VALUES (per item): {_csv(state.my_values)}",
        f"LAST_PARTNER_ACT: {state.partner_last_act or 'NONE'}",
        f"LAST_OFFER (items for me): {_csv(offer) if offer else 'NONE'}"
        + (f" (worth {worth(state.my_values, offer)} to me)" if offer else ""),
        f"MY_LAST_OFFER: {_csv(state.my_last_offer) if state.my_last_offer else 'NONE'}",
        f"TURNS_REMAINING: {state.turns_remaining}",
        f"CAPS (0 <= oA[i] <= cap): {_csv(state.counts)}",
    ]
    return "\n".join(lines)


def _things(allocation: Sequence[int]) -> str:
    parts = [
        f"{n} {item}{'s' if n != 1 else ''}" for n, item in zip(allocation, ITEMS, strict=True)
    ]
    return ", ".join(parts)


def encode_natural(state: NegotiationState) -> str:
    values = ", ".join(
        f"a {item} is worth {v}" for item, v in zip(ITEMS, state.my_values, strict=True)
    )
    lines = [f"On the table: {_things(state.counts)}. To me {values}."]
    if state.partner_last_act is None:
        lines.append("The partner has not moved yet.")
    elif state.partner_offer is not None and state.partner_last_act in OFFER_ACTS:
        worth_me = worth(state.my_values, state.partner_offer)
        lines.append(
            f"The partner's last act was {state.partner_last_act}: it offers me "
            f"{_things(state.partner_offer)} (worth {worth_me} to me)."
        )
    else:
        lines.append(f"The partner's last act was {state.partner_last_act}.")
    if state.my_last_offer is not None:
        lines.append(f"I last asked for {_things(state.my_last_offer)}.")
    lines.append(f"{state.turns_remaining} turns remain, mine included.")
    return " ".join(lines)


_TASK = (
    "You are assisting a negotiator agent in Deal or No Deal. Two agents split books, hats "
    "and balls; each has private values per item, and everything is worth 10 points in all "
    "to each. The acts are PROPOSE (oA: how many books, hats and balls I get, the partner "
    "getting the rest), INSIST (repeat my last offer), AGREE (accept the partner's last "
    "offer; only after it proposed or insisted), DISAGREE (refuse it) and END (stop without "
    "a deal). A deal pays me the value of my items; no deal, END or running out of turns "
    "pays 0. Objective: maximize dot(my_values, oA) in a deal the partner accepts, with "
    "0 <= oA[i] <= counts[i]. If the partner proposed or insisted and its offer is worth as "
    "much to me as what I would ask for, AGREE. Avoid END while turns remain."
)
_ANSWER = (
    "one JSON object on a single line with keys act_type (one of {acts}), oA (a list of 3 "
    "integers: books, hats, balls for me, each from 0 to its cap) and confidence (a number "
    "from 0 to 1)"
)


def _legal_act_names(state: NegotiationState) -> str:
    legal = set(legal_actions(state))
    acts = [a.value for a in ACTS if any(ACTIONS[i].startswith(a.value) for i in legal)]
    return ", ".join(acts)


# The prompt lab's picture ----------------------------------------------------------------

_DOND_ROW = 44
_DOND_TOKEN = 18
_DOND_OFFER_X = 160
_DOND_ASKED_X = 360
_DOND_COLUMNS = (
    ("item", 8),
    ("my value", 92),
    ("offered to me: ■ mine, □ theirs", _DOND_OFFER_X),
    ("I asked", _DOND_ASKED_X),
)
_DOND_WIDTH = 440


def _dond_text(parent: ET.Element, x: float, y: float, text: str, **attrs: str) -> None:
    node = ET.SubElement(
        parent,
        "text",
        {
            "x": f"{x:g}",
            "y": f"{y:g}",
            "font-family": "sans-serif",
            "font-size": "13",
            "fill": "currentColor",
            **attrs,
        },
    )
    node.text = text


def draw(state: DondState) -> str:
    """One row per item: its name and my value of one, then its count as tokens, those the
    partner's latest offer gives me filled (the rest it keeps), and my own last ask. The
    partner's values are private to it, so they are not in the state and not drawn."""
    offer, asked = state.partner_offer, state.my_last_offer
    height = _DOND_ROW * (len(ITEMS) + 1) + svg.CAPTION + 8
    root = svg.document(_DOND_WIDTH, height, "Deal-or-No-Deal: the items, my values and the offers")
    head = ET.SubElement(root, "g", {"class": "header"})
    for title, x in _DOND_COLUMNS:
        _dond_text(head, x, 24, title, fill="#6b7280", **{"font-size": "12"})
    grid = ET.SubElement(root, "g", {"class": "grid"})
    for i, item in enumerate(ITEMS):
        y0 = _DOND_ROW * (i + 1)
        count, value = state.counts[i], state.my_values[i]
        offered = offer[i] if offer is not None else None
        cell = ET.SubElement(
            grid,
            "g",
            {
                "class": "cell",
                "data-item": item,
                "data-count": str(count),
                "data-value": str(value),
                **({"data-offered": str(offered)} if offered is not None else {}),
                **({"data-asked": str(asked[i])} if asked is not None else {}),
            },
        )
        ET.SubElement(
            cell,
            "rect",
            {
                "x": "0",
                "y": f"{y0:g}",
                "width": f"{_DOND_WIDTH:g}",
                "height": f"{_DOND_ROW:g}",
                "fill": "#f6f7f9" if i % 2 == 0 else "#ffffff",
                "class": "ground",
            },
        )
        middle = y0 + _DOND_ROW / 2
        _dond_text(cell, 8, middle + 5, f"{count} × {item}", **{"font-weight": "600"})
        _dond_text(cell, 92, middle + 5, str(value))
        for t in range(count):
            mine = offered is not None and t < offered
            ET.SubElement(
                cell,
                "rect",
                {
                    "x": f"{_DOND_OFFER_X + t * (_DOND_TOKEN + 6):g}",
                    "y": f"{middle - _DOND_TOKEN / 2:g}",
                    "width": f"{_DOND_TOKEN:g}",
                    "height": f"{_DOND_TOKEN:g}",
                    "rx": "4",
                    "fill": "#2f6fde" if mine else "none",
                    "stroke": "#2f6fde",
                    "stroke-width": "2",
                    "class": "token offered" if mine else "token",
                },
            )
        _dond_text(cell, _DOND_ASKED_X, middle + 5, str(asked[i]) if asked is not None else "—")
        shown = f"{count} {item}, worth {value} each to me"
        if offered is not None:
            shown += f"; the partner offers me {offered}"
        ET.SubElement(cell, "title").text = shown
    last = state.partner_last_act.value if state.partner_last_act is not None else "not moved yet"
    summary = f"partner: {last}"
    if offer is not None:
        summary += f" · its offer is worth {worth(state.my_values, offer)} of {TOTAL_VALUE} to me"
    summary += f" · {state.turns_remaining} turns left"
    _dond_text(
        root,
        _DOND_WIDTH / 2,
        height - 10,
        summary,
        **{"text-anchor": "middle", "font-size": "12", "class": "caption"},
    )
    return svg.to_text(root)


class DondDomain(ServerDomain[DondHintRequest]):
    name = "dond"
    rule_version = "2"
    history_label = "My recent actions (oldest first)"
    question_text = "What should I do next?"

    def task(self, request: DondHintRequest) -> str:
        return _TASK

    def encode(self, request: DondHintRequest) -> str:
        state = request.state.negotiation()
        if request.options.encoding is DondEncoding.natural:
            return encode_natural(state)
        return encode_fields(state)

    def goal(self, request: DondHintRequest) -> str:
        return request.goal or "the best deal the partner accepts"

    def answer_format(self, request: DondHintRequest, answers: Sequence[str]) -> str:
        return _ANSWER.format(acts=_legal_act_names(request.state.negotiation()))

    def cot_steps(self, request: DondHintRequest) -> str:
        return (
            "what the partner's offer is worth to me, what the partner may accept, and "
            "whether to agree, insist or propose"
        )

    def candidates(self, request: DondHintRequest) -> list[str]:
        return candidates(request)

    def normalise(self, request: DondHintRequest, answer: str) -> str:
        # One canonical text per action, so that any admitted spelling matches a candidate.
        index = read_answer(request.state.negotiation(), answer.strip())
        return f"action {index}" if index is not None else "invalid " + " ".join(answer.split())

    def to_action(self, request: DondHintRequest, answer: str) -> str | None:
        return to_action(request, answer)

    def answer_confidence(self, request: DondHintRequest, answer: str) -> float | None:
        return stated_confidence(answer)

    def mock_rule(self, request: DondHintRequest) -> str:
        return mock_rule(request)

    def examples(self) -> Sequence[DondHintRequest]:
        return _EXAMPLES

    def student_features(self, request: DondHintRequest) -> np.ndarray:
        """The counts, my values, the partner's last act and offer, my last offer and the
        turns left, scaled to about [0, 1]."""
        import numpy as np

        state = request.state
        last = [float(state.partner_last_act == act) for act in ACTS]
        offer = state.partner_offer or (0, 0, 0)
        mine = state.my_last_offer or (0, 0, 0)
        values = [
            *(c / MAX_COUNT for c in state.counts),
            *(v / TOTAL_VALUE for v in state.my_values),
            *last,
            float(state.partner_offer is not None),
            *(o / MAX_COUNT for o in offer),
            float(state.my_last_offer is not None),
            *(o / MAX_COUNT for o in mine),
            state.turns_remaining / MAX_TURNS,
        ]
        return np.asarray(values, dtype=np.float32)

    def student_mask(self, request: DondHintRequest) -> list[bool]:
        legal = set(legal_actions(request.state.negotiation()))
        return [index in legal for index in range(len(ACTIONS))]

    def picture(self, request: DondHintRequest) -> str:
        return draw(request.state)


_EXAMPLES: tuple[DondHintRequest, ...] = (
    DondHintRequest.model_validate(
        {
            "domain": "dond",
            "state": {"counts": [3, 2, 1], "my_values": [2, 1, 2], "turns_remaining": 10},
        }
    ),
    DondHintRequest.model_validate(
        {
            "domain": "dond",
            "state": {
                "counts": [3, 2, 1],
                "my_values": [2, 1, 2],
                "partner_last_act": "PROPOSE",
                "partner_offer": [3, 0, 1],
                "my_last_offer": [3, 0, 0],
                "turns_remaining": 8,
            },
        }
    ),
)

DOMAIN = DondDomain()
