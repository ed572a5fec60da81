"""Deal-or-No-Deal (Lewis et al. 2017; thesis section 5.3.2): the game's rules that the server
and the trainer share — items, acts, the flat action set and which actions are legal.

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
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import Final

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
