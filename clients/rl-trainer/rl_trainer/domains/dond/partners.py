"""Who the agent negotiates with in Deal-or-No-Deal, and the expert that plays the agent's side.

Partners:

- ``heuristic``, the thesis's: it accepts an offer worth at least 0.55 of its maximum to it,
  or 0.5 after an INSIST; otherwise it proposes to keep all but one of each item, whatever
  its values. That counter-offer can be exploited: "propose anything, then AGREE" takes
  (1, 1, 1), on average 6.2 of 10 points with a deal every time, and PPO learns just that
  (``benchmarks/dond.py``'s exploit row).
- ``value-aware``, the results' partner: it accepts as the thesis's does, but its
  counter-offer weighs its own values: it keeps the cheapest share worth at least 0.8 of
  its maximum to it (fewest items on ties) and leaves the agent the rest. Agreeing to it
  takes what the partner does not want; more needs an offer the partner accepts, which only
  its (hidden) values decide.
- ``bargainer``: a target and a bottom line (shares of its maximum); what it asks for falls
  linearly from the target at the first turn to the bottom line at the last; it accepts an
  offer worth at least what it currently asks, proposes the cheapest share that is, and
  INSISTs when that is its previous offer again.
- ``random``: uniform over its legal acts (but END when it opens), a PROPOSE's allocation
  uniform within the counts.

A partner lives for one episode. The expert knows the scenario (the partner's values too)
and the partner's acceptance rule. Returns are normalised by the best deal a partner would
accept or offer within the episode's ``Horizon``: who opens decides whether the partner's
last answer comes with 1 turn left or 2, and a bargainer asks more at 2.

>>> from rl_trainer.domains.dond.scenarios import Scenario
>>> s = Scenario(counts=(1, 2, 3), my_values=(4, 0, 2), partner_values=(0, 2, 2))
>>> partner = make_partner("heuristic", s)
>>> partner.accepts((0, 2, 1), insisted=False, turns_remaining=9)  # worth 6 of 10 to it
True
>>> state = NegotiationState(s.counts, s.my_values, None, None, None, 10)
>>> decode_action(expert_action(state, s, partner))  # 8 for me, 6 of 10 for it
(<Act.PROPOSE: 'PROPOSE'>, (1, 0, 2))
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

from hintrl_schemas.domains.dond import (
    MAX_TURNS,
    OFFER_ACTS,
    Act,
    Allocation,
    NegotiationState,
    action_index,
    allocations_within,
    decode_action,
    remainder,
    worth,
)
from rl_trainer.domains.dond.scenarios import Scenario

PartnerName = Literal["heuristic", "value-aware", "bargainer", "random"]
PARTNERS: tuple[PartnerName, ...] = ("heuristic", "value-aware", "bargainer", "random")


@dataclass(frozen=True)
class PartnerView:
    """What the partner sees when it moves."""

    agent_act: Act | None
    """The agent's last act; None when the partner opens."""
    agent_offer: Allocation | None
    """The agent's offer of items for the agent, when ``agent_act`` is PROPOSE or INSIST."""
    turns_remaining: int
    """Turns left, this move included."""


@dataclass(frozen=True)
class Horizon:
    """When, in an episode of ``max_turns`` turns, the partner can still deal with the agent."""

    last_answer: int | None
    """The fewest turns left at which the partner answers an offer of the agent's (1 or 2;
    None when the agent never has a move with an offer the partner can answer)."""
    insist: bool
    """Whether the agent can INSIST on an earlier offer (it has two such moves)."""
    partner_offers: bool
    """Whether the agent can AGREE to an offer of the partner's (the partner moves with at
    least 2 turns left)."""

    @classmethod
    def of(cls, max_turns: int, *, agent_starts: bool) -> Horizon:
        """The turns alternate from the opener's ``max_turns`` down to 1; an offer made with
        t left is answered with t - 1 left, so an offer needs t >= 2."""
        first = max_turns if agent_starts else max_turns - 1
        offers = list(range(first, 1, -2))
        partner_first = max_turns if not agent_starts else max_turns - 1
        return cls(
            last_answer=offers[-1] - 1 if offers else None,
            insist=len(offers) >= 2,
            partner_offers=partner_first >= 2,
        )


THESIS_HORIZON = Horizon.of(MAX_TURNS, agent_starts=True)
"""Ten turns, the agent opening: the partner answers last with 1 turn left."""


@dataclass(frozen=True)
class PartnerMove:
    act: Act
    offer_to_agent: Allocation | None = None
    """The items a PROPOSE or INSIST leaves to the agent."""


class Partner(Protocol):
    name: PartnerName

    def respond(self, view: PartnerView, rng: np.random.Generator) -> PartnerMove: ...

    def accepts(self, share: Allocation, *, insisted: bool, turns_remaining: int) -> bool:
        """Whether it accepts ``share`` for itself, offered with ``turns_remaining`` left at its
        move (True for every share it might accept)."""
        ...

    def best_deal_value(self, horizon: Horizon) -> int:
        """The most the agent can get in a deal with this partner within ``horizon``: the
        best share it would accept or offer there. Returns are normalised by it."""
        ...


class HeuristicPartner:
    """The thesis's partner; its thresholds are shares of its maximum (always 10 here)."""

    name: PartnerName = "heuristic"

    def __init__(self, scenario: Scenario, threshold: float = 0.55, after_insist: float = 0.5):
        self.scenario = scenario
        self.threshold = threshold
        self.after_insist = after_insist

    def accepts(self, share: Allocation, *, insisted: bool, turns_remaining: int) -> bool:
        threshold = self.after_insist if insisted else self.threshold
        total = worth(self.scenario.partner_values, self.scenario.counts)
        return worth(self.scenario.partner_values, share) >= threshold * total

    def counter_offer(self) -> Allocation:
        b, h, k = (min(1, c) for c in self.scenario.counts)
        return b, h, k

    def respond(self, view: PartnerView, rng: np.random.Generator) -> PartnerMove:
        if view.agent_offer is not None and self.accepts(
            remainder(self.scenario.counts, view.agent_offer),
            insisted=view.agent_act is Act.INSIST,
            turns_remaining=view.turns_remaining,
        ):
            return PartnerMove(Act.AGREE)
        return PartnerMove(Act.PROPOSE, self.counter_offer())

    def best_deal_value(self, horizon: Horizon) -> int:
        s = self.scenario
        values = [worth(s.my_values, self.counter_offer())] if horizon.partner_offers else []
        if horizon.last_answer is not None:
            values += [
                worth(s.my_values, a)
                for a in allocations_within(s.counts)
                if self.accepts(
                    remainder(s.counts, a),
                    insisted=horizon.insist,
                    turns_remaining=horizon.last_answer,
                )
            ]
        return max(values, default=0)


def cheapest_share(scenario: Scenario, points: float) -> Allocation:
    """The share worth least to the partner among those worth at least ``points`` to it,
    the fewest items on ties (the whole of the items is always among them)."""
    values = scenario.partner_values
    return min(
        (a for a in allocations_within(scenario.counts) if worth(values, a) >= points),
        key=lambda a: (worth(values, a), sum(a), a),
    )


class ValueAwarePartner(HeuristicPartner):
    """The thesis's acceptance rule; its counter-offer keeps the cheapest share worth at
    least ``ask`` of its maximum to it.

    >>> from rl_trainer.domains.dond.scenarios import Scenario
    >>> s = Scenario(counts=(1, 2, 3), my_values=(4, 0, 2), partner_values=(0, 2, 2))
    >>> ValueAwarePartner(s).counter_offer()  # it keeps a hat and the balls, 8 of its 10
    (1, 1, 0)
    """

    name: PartnerName = "value-aware"

    def __init__(
        self,
        scenario: Scenario,
        threshold: float = 0.55,
        after_insist: float = 0.5,
        ask: float = 0.8,
    ):
        super().__init__(scenario, threshold, after_insist)
        if not threshold <= ask <= 1.0:
            raise ValueError(f"need threshold <= ask <= 1, got {threshold} and {ask}")
        self.ask = ask

    def counter_offer(self) -> Allocation:
        s = self.scenario
        return remainder(s.counts, cheapest_share(s, self.ask * worth(s.partner_values, s.counts)))


class BargainerPartner:
    """Asks for ``target`` of its maximum at the first turn, conceding linearly to ``bottom``
    at the last; never accepts less than it asks."""

    name: PartnerName = "bargainer"

    def __init__(
        self,
        scenario: Scenario,
        target: float = 0.8,
        bottom: float = 0.5,
        max_turns: int = MAX_TURNS,
    ):
        if not 0.0 <= bottom <= target <= 1.0:
            raise ValueError(f"need 0 <= bottom <= target <= 1, got {bottom} and {target}")
        self.scenario = scenario
        self.target = target
        self.bottom = bottom
        self.max_turns = max_turns
        self._last_offer: Allocation | None = None

    def asking(self, turns_remaining: int) -> float:
        """What it asks for, in points, at a move with ``turns_remaining`` left."""
        progress = (turns_remaining - 1) / max(self.max_turns - 1, 1)
        share = self.bottom + (self.target - self.bottom) * min(max(progress, 0.0), 1.0)
        return share * worth(self.scenario.partner_values, self.scenario.counts)

    def accepts(self, share: Allocation, *, insisted: bool, turns_remaining: int) -> bool:
        return worth(self.scenario.partner_values, share) >= self.asking(turns_remaining)

    def respond(self, view: PartnerView, rng: np.random.Generator) -> PartnerMove:
        s = self.scenario
        if view.agent_offer is not None and self.accepts(
            remainder(s.counts, view.agent_offer),
            insisted=view.agent_act is Act.INSIST,
            turns_remaining=view.turns_remaining,
        ):
            return PartnerMove(Act.AGREE)
        # The cheapest share that meets its ask, leaving the agent as many items as it can.
        offer = remainder(s.counts, cheapest_share(s, self.asking(view.turns_remaining)))
        act = Act.INSIST if offer == self._last_offer else Act.PROPOSE
        self._last_offer = offer
        return PartnerMove(act, offer)

    def best_deal_value(self, horizon: Horizon) -> int:
        # It asks least at its last answer; its own offers there ask no less, so they are
        # among the shares it accepts at or before that turn.
        s = self.scenario
        turns = horizon.last_answer
        if turns is None:
            turns = 2 if horizon.partner_offers else None
        if turns is None:
            return 0
        return max(
            worth(s.my_values, a)
            for a in allocations_within(s.counts)
            if self.accepts(remainder(s.counts, a), insisted=False, turns_remaining=turns)
        )


class RandomPartner:
    """Any legal act, uniformly; it might accept any offer."""

    name: PartnerName = "random"

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self._last_offer: Allocation | None = None

    def accepts(self, share: Allocation, *, insisted: bool, turns_remaining: int) -> bool:
        return True

    def respond(self, view: PartnerView, rng: np.random.Generator) -> PartnerMove:
        acts = [Act.PROPOSE]
        if self._last_offer is not None:
            acts.append(Act.INSIST)
        if view.agent_act in OFFER_ACTS:
            acts += [Act.AGREE, Act.DISAGREE]
        if view.agent_act is not None:
            # Ending at the opening move would end an episode before the agent's first move.
            acts.append(Act.END)
        act = acts[int(rng.integers(len(acts)))]
        if act is Act.PROPOSE:
            options = allocations_within(self.scenario.counts)
            self._last_offer = options[int(rng.integers(len(options)))]
        if act in OFFER_ACTS:
            return PartnerMove(act, self._last_offer)
        return PartnerMove(act)

    def best_deal_value(self, horizon: Horizon) -> int:
        return worth(self.scenario.my_values, self.scenario.counts)


def make_partner(name: PartnerName, scenario: Scenario, *, max_turns: int = MAX_TURNS) -> Partner:
    """``max_turns``: the episode's, over which a bargainer spreads its concessions."""
    if name == "heuristic":
        return HeuristicPartner(scenario)
    if name == "value-aware":
        return ValueAwarePartner(scenario)
    if name == "bargainer":
        return BargainerPartner(scenario, max_turns=max_turns)
    if name == "random":
        return RandomPartner(scenario)
    raise ValueError(f"unknown partner {name!r}; known: {', '.join(PARTNERS)}")


def expert_action(state: NegotiationState, scenario: Scenario, partner: Partner) -> int:
    """The act (a flat action index) that gets me the most among the deals the partner
    accepts: AGREE when its offer is at least that good, INSIST when repeating my last offer
    is what gets it accepted, and a PROPOSE otherwise — now, or one round early when only a
    later INSIST (after 0.5 instead of 0.55, or after a bargainer's concession) is accepted.
    """
    counts, mine, t = scenario.counts, scenario.my_values, state.turns_remaining
    options = allocations_within(counts)

    def accepted(allocation: Allocation, insisted: bool, turns: int) -> bool:
        return partner.accepts(
            remainder(counts, allocation), insisted=insisted, turns_remaining=turns
        )

    def rank(allocation: Allocation) -> tuple[int, int]:
        # Ties go to the deal worth more to the partner: a fairer offer, no less for me.
        return worth(mine, allocation), worth(scenario.partner_values, allocation)

    # (my value, preference among equal values, action); the partner answers at t - 1.
    plans: list[tuple[int, int, int]] = []
    if state.partner_last_act in OFFER_ACTS and state.partner_offer is not None:
        plans.append((worth(mine, state.partner_offer), 3, action_index(Act.AGREE)))
    if t >= 2:
        if state.my_last_offer is not None and accepted(state.my_last_offer, True, t - 1):
            plans.append((worth(mine, state.my_last_offer), 2, action_index(Act.INSIST)))
        now = [a for a in options if accepted(a, False, t - 1)]
        if now:
            best = max(now, key=rank)
            plans.append((worth(mine, best), 1, action_index(Act.PROPOSE, best)))
    if t >= 4:
        later = [a for a in options if accepted(a, True, t - 3)]
        if later:
            best = max(later, key=rank)
            plans.append((worth(mine, best), 0, action_index(Act.PROPOSE, best)))
    if plans:
        return max(plans)[2]
    if t >= 2:
        # Nothing it would accept: ask for everything and see.
        return action_index(Act.PROPOSE, counts)
    return action_index(Act.END)


__all__ = [
    "PARTNERS",
    "THESIS_HORIZON",
    "BargainerPartner",
    "HeuristicPartner",
    "Horizon",
    "Partner",
    "PartnerMove",
    "PartnerName",
    "PartnerView",
    "RandomPartner",
    "ValueAwarePartner",
    "cheapest_share",
    "decode_action",
    "expert_action",
    "make_partner",
]
