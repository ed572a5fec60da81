"""Deal-or-No-Deal (Lewis et al. 2017; thesis section 5.3.2): the game's rules that the server
and the trainer share — items, acts, the flat action set and which actions are legal — and
the domain's wire contract (options, the state at the agent's move, the request).

Two agents split books, hats and balls over at most ten turns, counted over both agents'
moves. One flat action set serves the env, the hint and the mask: every allocation for me
(``PROPOSE(b,h,k)``, each count 0 to 4, masked by the real counts) and the four other acts.

>>> len(ACTIONS), ACTIONS[action_index(Act.PROPOSE, (1, 2, 0))], ACTIONS[-1]
(129, 'PROPOSE(1,2,0)', 'END')
>>> decode_action(action_index(Act.INSIST))
(<Act.INSIST: 'INSIST'>, None)
>>> state = NegotiationState((1, 2, 3), (4, 0, 2), Act.PROPOSE, (1, 1, 1), None, 9)
>>> [a.value for a in legal_acts(state)], len(legal_actions(state))
(['PROPOSE', 'AGREE', 'DISAGREE', 'END'], 27)
>>> DondHintRequest.model_validate(EXAMPLE_REQUEST).state.negotiation() == state
True
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum
from types import MappingProxyType
from typing import Annotated, Any, Final, Literal

from msgspec import Meta, Struct
from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    ValidationInfo,
    field_validator,
    model_validator,
)

from hintrl_schemas.base import MAX_HISTORY, HintRequestBase, OptionsBase, Prompting
from hintrl_schemas.domains.base import DomainSpec
from hintrl_schemas.wire import WireRequestBase

ITEMS: Final = ("book", "hat", "ball")
MIN_COUNT: Final = 1
MAX_COUNT: Final = 4
MIN_ITEMS: Final = 5
MAX_ITEMS: Final = 7
TOTAL_VALUE: Final = 10
"""Each agent's values satisfy Σ count·value = 10."""
MAX_TURNS: Final = 10

Allocation = tuple[int, int, int]
"""How many books, hats and balls one side gets."""


class Act(StrEnum):
    """The thesis's dialogue acts, in its index order (``act_type`` 0 to 4)."""

    PROPOSE = "PROPOSE"
    INSIST = "INSIST"
    AGREE = "AGREE"
    DISAGREE = "DISAGREE"
    END = "END"


ACTS: Final = tuple(Act)
OFFER_ACTS: Final = frozenset({Act.PROPOSE, Act.INSIST})
"""The acts that put an allocation on the table, which the other side may then agree to."""

ALLOCATIONS: Final[tuple[Allocation, ...]] = tuple(
    (b, h, k) for b, h, k in itertools.product(range(MAX_COUNT + 1), repeat=3)
)
_ALLOCATION_INDEX: Final = {a: i for i, a in enumerate(ALLOCATIONS)}
_OTHER_ACTS: Final = (Act.INSIST, Act.AGREE, Act.DISAGREE, Act.END)


def allocation_name(allocation: Allocation) -> str:
    return "PROPOSE({},{},{})".format(*allocation)


ACTIONS: Final[tuple[str, ...]] = tuple(allocation_name(a) for a in ALLOCATIONS) + tuple(
    a.value for a in _OTHER_ACTS
)
"""The flat action set: 125 proposals, then INSIST, AGREE, DISAGREE and END."""
N_ACTIONS: Final = len(ACTIONS)


def action_index(act: Act, allocation: Allocation | None = None) -> int:
    """The flat index of an act (and, for PROPOSE, its allocation for me)."""
    if act is Act.PROPOSE:
        if allocation is None:
            raise ValueError("PROPOSE needs an allocation")
        return _ALLOCATION_INDEX[allocation]
    return len(ALLOCATIONS) + _OTHER_ACTS.index(act)


def decode_action(index: int) -> tuple[Act, Allocation | None]:
    """The act of a flat index and, for PROPOSE, its allocation for me."""
    if not 0 <= index < N_ACTIONS:
        raise ValueError(f"action {index} is not in 0..{N_ACTIONS - 1}")
    if index < len(ALLOCATIONS):
        return Act.PROPOSE, ALLOCATIONS[index]
    return _OTHER_ACTS[index - len(ALLOCATIONS)], None


def worth(values: Sequence[int], allocation: Sequence[int]) -> int:
    """What an allocation is worth to the side with these values."""
    return sum(v * n for v, n in zip(values, allocation, strict=True))


def within(allocation: Sequence[int], counts: Sequence[int]) -> bool:
    return all(0 <= n <= c for n, c in zip(allocation, counts, strict=True))


def remainder(counts: Sequence[int], allocation: Sequence[int]) -> Allocation:
    """What the other side gets when one side gets ``allocation``."""
    b, h, k = (c - n for c, n in zip(counts, allocation, strict=True))
    return b, h, k


@functools.cache
def allocations_within(counts: Allocation) -> tuple[Allocation, ...]:
    return tuple(a for a in ALLOCATIONS if within(a, counts))


@dataclass(frozen=True)
class NegotiationState:
    """What the agent knows at its move: all a hint needs, and all that legality depends on."""

    counts: Allocation
    my_values: Allocation
    partner_last_act: Act | None
    """None before the partner has moved."""
    partner_offer: Allocation | None
    """The partner's latest offer of items to me, None if it has made none."""
    my_last_offer: Allocation | None
    """My latest offer for me (what INSIST repeats), None if I have made none."""
    turns_remaining: int


def legal_acts(state: NegotiationState) -> list[Act]:
    """PROPOSE and END always; INSIST once I have offered; AGREE and DISAGREE answer an offer."""
    acts = [Act.PROPOSE]
    if state.my_last_offer is not None:
        acts.append(Act.INSIST)
    if state.partner_last_act in OFFER_ACTS:
        acts += [Act.AGREE, Act.DISAGREE]
    acts.append(Act.END)
    return acts


def legal_actions(state: NegotiationState) -> list[int]:
    """The flat indices of the legal actions, in index order."""
    return list(_legal(state))


def action_mask(state: NegotiationState) -> list[bool]:
    legal = set(_legal(state))
    return [i in legal for i in range(N_ACTIONS)]


# The env asks for the mask at every step, and a few thousand states cover most episodes.
@functools.lru_cache(maxsize=8192)
def _legal(state: NegotiationState) -> tuple[int, ...]:
    out = [action_index(Act.PROPOSE, a) for a in allocations_within(state.counts)]
    out += [action_index(act) for act in legal_acts(state) if act is not Act.PROPOSE]
    return tuple(out)


# The wire contract ----------------------------------------------------------------------------


class DondEncoding(StrEnum):
    """How the state is written into the prompt."""

    fields = "fields"
    """The thesis's labelled fields (``COUNTS: 1,2,3`` …), one per line."""
    natural = "natural"
    """The same facts in sentences."""


class DondAbstraction(StrEnum):
    """What the model answers with: the thesis's strict single-line JSON."""

    json = "json"


DEFAULT_OPTIONS: Final[MappingProxyType[str, Any]] = MappingProxyType(
    {"encoding": "fields", "prompting": "zero_shot", "abstraction": "json"}
)
"""The options a request gets for each one it leaves out: set here and nowhere else."""


class DondOptions(OptionsBase):
    encoding: DondEncoding = DondEncoding(DEFAULT_OPTIONS["encoding"])
    prompting: Prompting = Prompting(DEFAULT_OPTIONS["prompting"])
    abstraction: DondAbstraction = DondAbstraction(DEFAULT_OPTIONS["abstraction"])


class DondWireOptions(Struct, frozen=True, forbid_unknown_fields=True):
    encoding: DondEncoding = DondEncoding(DEFAULT_OPTIONS["encoding"])
    prompting: Prompting = Prompting(DEFAULT_OPTIONS["prompting"])
    abstraction: DondAbstraction = DondAbstraction(DEFAULT_OPTIONS["abstraction"])


Count = Annotated[int, Field(ge=MIN_COUNT, le=MAX_COUNT, strict=True)]
Value = Annotated[int, Field(ge=0, le=TOTAL_VALUE, strict=True)]
Share = Annotated[int, Field(ge=0, le=MAX_COUNT, strict=True)]


def _action_name(name: str) -> str:
    if name not in _ACTION_SET:
        raise ValueError(f"{name!r} is not a DoND action (PROPOSE(b,h,k), INSIST, AGREE, …)")
    return name


_ACTION_SET: Final = frozenset(ACTIONS)
ActionName = Annotated[str, AfterValidator(_action_name)]


class DondState(BaseModel):
    """What the agent knows at its move; the partner's values are private to the partner."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    counts: tuple[Count, Count, Count] = Field(
        description=f"Books, hats and balls: each {MIN_COUNT} to {MAX_COUNT}, "
        f"{MIN_ITEMS} to {MAX_ITEMS} in all."
    )
    my_values: tuple[Value, Value, Value] = Field(
        description=f"My value of one book, hat and ball; Σ count·value = {TOTAL_VALUE}."
    )
    partner_last_act: Act | None = Field(
        default=None, description="The partner's last act; null before it has moved."
    )
    partner_offer: tuple[Share, Share, Share] | None = Field(
        default=None, description="The partner's latest offer of items to me, within the counts."
    )
    my_last_offer: tuple[Share, Share, Share] | None = Field(
        default=None, description="My latest offer for me (what INSIST repeats)."
    )
    turns_remaining: Annotated[int, Field(ge=1, le=MAX_TURNS, strict=True)] = Field(
        description="Turns left, this move included (ten over both agents' moves)."
    )

    @field_validator("counts")
    @classmethod
    def _items_in_all(cls, counts: Allocation) -> Allocation:
        if not MIN_ITEMS <= sum(counts) <= MAX_ITEMS:
            raise ValueError(f"{MIN_ITEMS} to {MAX_ITEMS} items in all, got {sum(counts)}")
        return counts

    @field_validator("my_values")
    @classmethod
    def _total_value(cls, values: Allocation, info: ValidationInfo) -> Allocation:
        counts = info.data.get("counts")
        if counts is not None and worth(values, counts) != TOTAL_VALUE:
            raise ValueError(
                f"Σ count·value must be {TOTAL_VALUE}, got {worth(values, counts)} for "
                f"counts {list(counts)}"
            )
        return values

    @field_validator("partner_offer", "my_last_offer")
    @classmethod
    def _within_counts(cls, offer: Allocation | None, info: ValidationInfo) -> Allocation | None:
        counts = info.data.get("counts")
        if offer is not None and counts is not None and not within(offer, counts):
            raise ValueError(f"the allocation {list(offer)} exceeds the counts {list(counts)}")
        return offer

    @model_validator(mode="after")
    def _an_offer_backs_an_offer_act(self) -> DondState:
        if self.partner_last_act in OFFER_ACTS and self.partner_offer is None:
            raise ValueError(f"partner_last_act {self.partner_last_act} needs partner_offer")
        return self

    def negotiation(self) -> NegotiationState:
        return NegotiationState(
            self.counts,
            self.my_values,
            self.partner_last_act,
            self.partner_offer,
            self.my_last_offer,
            self.turns_remaining,
        )


class DondHintRequest(HintRequestBase):
    domain: Literal["dond"]
    options: DondOptions = Field(default_factory=DondOptions)
    state: DondState
    history: Annotated[list[ActionName], Field(max_length=MAX_HISTORY)] = Field(
        default_factory=list, description="My last p actions (flat action names), oldest first."
    )


WireCount = Annotated[int, Meta(ge=MIN_COUNT, le=MAX_COUNT)]
WireValue = Annotated[int, Meta(ge=0, le=TOTAL_VALUE)]
WireShare = Annotated[int, Meta(ge=0, le=MAX_COUNT)]


class DondWireState(Struct, frozen=True, forbid_unknown_fields=True):
    """``DondState`` for the hot path: the small fields only; pydantic checks the sums."""

    counts: tuple[WireCount, WireCount, WireCount]
    my_values: tuple[WireValue, WireValue, WireValue]
    turns_remaining: Annotated[int, Meta(ge=1, le=MAX_TURNS)]
    partner_last_act: Act | None = None
    partner_offer: tuple[WireShare, WireShare, WireShare] | None = None
    my_last_offer: tuple[WireShare, WireShare, WireShare] | None = None


class DondWireRequest(WireRequestBase, frozen=True, tag="dond"):
    state: DondWireState
    options: DondWireOptions = DondWireOptions()
    history: Annotated[list[str], Meta(max_length=MAX_HISTORY)] = []  # noqa: RUF012 - msgspec copies it


EXAMPLE_REQUEST: Final[dict[str, Any]] = {
    # The partner opened with one of each item; the book is worth 4 to me, a ball 2.
    "domain": "dond",
    "state": {
        "counts": [1, 2, 3],
        "my_values": [4, 0, 2],
        "partner_last_act": "PROPOSE",
        "partner_offer": [1, 1, 1],
        "turns_remaining": 9,
    },
    "goal": "",
    "history": [],
    "options": dict(DEFAULT_OPTIONS),
    "deadline_ms": 500,
}


def table_allocation(state: NegotiationState, index: int) -> Allocation:
    """The allocation for me that an action puts on the table: a PROPOSE's own, my last
    offer for INSIST, the partner's offer for AGREE, zeros otherwise (the JSON's ``oA``)."""
    act, allocation = decode_action(index)
    if allocation is not None:
        return allocation
    if act is Act.INSIST and state.my_last_offer is not None:
        return state.my_last_offer
    if act is Act.AGREE and state.partner_offer is not None:
        return state.partner_offer
    return 0, 0, 0


def structured(index: int) -> dict[str, Any]:
    """An action as ``Hint.proposal``: its act and, for PROPOSE, the allocation for me."""
    act, allocation = decode_action(index)
    return {"act_type": act.value, "oA": list(allocation) if allocation else None}


SPEC = DomainSpec(
    name="dond",
    actions=ACTIONS,
    request_model=DondHintRequest,
    wire_model=DondWireRequest,
    options_model=DondOptions,
    example=EXAMPLE_REQUEST,
    structure=structured,
)
