"""``dond-dataset``: the curated Deal-or-No-Deal contexts with the expert's act (thesis
Table 5.9: 100 contexts, on which Llama3-70B agreed with the dataset 85% of the time).

Each context is a state at the agent's move in a seeded negotiation with the heuristic
partner: the agent plays the expert or, at random, some other legal act (so that the states
are not only the expert's own), and stops at a drawn move. The set is curated to a quota of
the expert's acts (proposals, agreements and insists), each state once. One JSON object per
line:

    {"id": 0, "seed": 1, "partner": "heuristic",
     "scenario": {"counts": [4, 1, 1], "my_values": [1, 6, 0], "partner_values": [2, 1, 1]},
     "state": {"counts": [4, 1, 1], "my_values": [1, 6, 0], "partner_last_act": "PROPOSE",
               "partner_offer": [1, 1, 1], "my_last_offer": [3, 0, 0], "turns_remaining": 5},
     "expert": {"act_type": "PROPOSE", "oA": [2, 1, 0], "action": 55,
                "action_name": "PROPOSE(2,1,0)"}}

``state`` is what a hint request carries; ``oA`` is the allocation for me that the act puts
on the table (the partner's offer for AGREE, my last offer for INSIST, zeros otherwise).

>>> contexts = build(DatasetArgs(size=6, quotas=(("PROPOSE", 3), ("AGREE", 2), ("INSIST", 1))))
>>> sorted(c["expert"]["act_type"] for c in contexts)
['AGREE', 'AGREE', 'INSIST', 'PROPOSE', 'PROPOSE', 'PROPOSE']
>>> contexts == build(DatasetArgs(size=6, quotas=(("PROPOSE", 3), ("AGREE", 2), ("INSIST", 1))))
True
"""

from __future__ import annotations

import json
import sys
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import tyro

from hintrl_schemas.domains.dond import (
    ACTIONS,
    Act,
    Allocation,
    NegotiationState,
    decode_action,
    table_allocation,
)
from rl_trainer.domains.dond.env import DondEnv
from rl_trainer.domains.dond.partners import PartnerName
from rl_trainer.domains.dond.scenarios import Scenario

MAX_DRAWS = 100_000
"""Episodes tried at most before the quotas are declared unreachable."""


@dataclass(frozen=True)
class DatasetArgs:
    """Writes the curated DoND contexts with the expert's act as JSON lines."""

    out: Path | None = None
    """Where to write; unset: standard output."""
    size: int = 100
    seed: int = 0
    """The first episode's seed; episode i uses seed + i."""
    partner: PartnerName = "heuristic"
    quotas: tuple[tuple[str, int], ...] = (("PROPOSE", 60), ("AGREE", 30), ("INSIST", 10))
    """How many contexts of each expert act; they must add up to --size."""
    explore: float = 0.5
    """The chance that the agent plays some other legal act instead of the expert's."""


def state_json(state: NegotiationState) -> dict[str, Any]:
    return {
        "counts": list(state.counts),
        "my_values": list(state.my_values),
        "partner_last_act": state.partner_last_act.value if state.partner_last_act else None,
        "partner_offer": list(state.partner_offer) if state.partner_offer else None,
        "my_last_offer": list(state.my_last_offer) if state.my_last_offer else None,
        "turns_remaining": state.turns_remaining,
    }


def scenario_json(scenario: Scenario) -> dict[str, list[int]]:
    return {
        "counts": list(scenario.counts),
        "my_values": list(scenario.my_values),
        "partner_values": list(scenario.partner_values),
    }


def _context(seed: int, args: DatasetArgs) -> tuple[NegotiationState, int, Scenario] | None:
    """One state of a seeded episode and the expert's action there."""
    rng = np.random.default_rng(seed)
    env = DondEnv(partner=args.partner, oracle=True)
    _, info = env.reset(seed=seed)
    stop = int(rng.integers(5))
    for _ in range(stop):
        legal = np.flatnonzero(info["action_mask"])
        action = info["oracle_action"]
        if rng.random() < args.explore:
            action = int(rng.choice(legal))
        _, _, terminated, _, info = env.step(action)
        if terminated:
            return None
    return info["state"], int(info["oracle_action"]), env.scenario


def build(args: DatasetArgs) -> list[dict[str, Any]]:
    quotas = dict(args.quotas)
    if sum(quotas.values()) != args.size:
        raise ValueError(f"the quotas add up to {sum(quotas.values())}, not --size {args.size}")
    unknown = set(quotas) - {a.value for a in Act}
    if unknown:
        raise ValueError(f"unknown acts in the quotas: {sorted(unknown)}")
    taken: Counter[str] = Counter()
    seen: set[tuple[NegotiationState, Allocation]] = set()
    contexts: list[dict[str, Any]] = []
    for i in range(MAX_DRAWS):
        if len(contexts) == args.size:
            return contexts
        found = _context(args.seed + i, args)
        if found is None:
            continue
        state, action, scenario = found
        act, _ = decode_action(action)
        key = (state, scenario.partner_values)
        if taken[act.value] >= quotas.get(act.value, 0) or key in seen:
            continue
        taken[act.value] += 1
        seen.add(key)
        contexts.append(
            {
                "id": len(contexts),
                "seed": args.seed + i,
                "partner": args.partner,
                "scenario": scenario_json(scenario),
                "state": state_json(state),
                "expert": {
                    "act_type": act.value,
                    "oA": list(table_allocation(state, action)),
                    "action": action,
                    "action_name": ACTIONS[action],
                },
            }
        )
    if len(contexts) == args.size:
        return contexts
    raise RuntimeError(f"only {dict(taken)} of the quotas {quotas} in {MAX_DRAWS} episodes")


def agreement(context: Mapping[str, Any], action: int | None) -> dict[str, bool]:
    """How a hint's action (None: no valid hint) compares with a context's expert act: the
    thesis's Table 5.9 counts ``act`` (the same act type) and ``exact`` (act and allocation:
    the same flat action)."""
    expert = context["expert"]
    if action is None:
        return {"valid": False, "act": False, "exact": False}
    act, _ = decode_action(action)
    return {
        "valid": True,
        "act": act.value == expert["act_type"],
        "exact": action == expert["action"],
    }


def load(path: str | Path) -> list[dict[str, Any]]:
    """The contexts of a file written by ``dond-dataset``."""
    return [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]


def main() -> None:
    args = tyro.cli(DatasetArgs)
    lines = "".join(json.dumps(c, separators=(",", ":")) + "\n" for c in build(args))
    if args.out is None:
        sys.stdout.write(lines)
    else:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(lines)
        print(f"{args.size} contexts → {args.out}", file=sys.stderr)
