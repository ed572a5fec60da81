"""Fixed policies' scores against a partner: the yardsticks a learnt agent is read against.

- ``expert``: knows the scenario (the partner's values too) and the partner's rule
  (``partners.expert_action``): the most a deal with this partner can give.
- ``propose, then AGREE``: asks for everything, then takes the partner's counter-offer.
  Against the thesis's heuristic that is (1, 1, 1) whatever its values, 6.2 of 10 points:
  an agent that learnt only this has learnt nothing about negotiating.
- ``random legal``: uniform over the legal acts.

Each plays the same seeded scenarios (seed i for episode i, who opens drawn by the seed).

>>> row = play("value-aware", EXPLOIT, episodes=50)
>>> row.deal_rate, row.raw < play("value-aware", "expert", episodes=50).raw
(1.0, True)
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass

import numpy as np

from hintrl_schemas.domains.dond import OFFER_ACTS, Act, action_index
from rl_trainer.domains.dond.env import DondEnv
from rl_trainer.domains.dond.partners import PartnerName

EXPERT = "expert"
EXPLOIT = "propose, then AGREE"
RANDOM = "random legal"
POLICIES = (EXPERT, EXPLOIT, RANDOM)
REFERENCE_EPISODES = 1_000


@dataclass(frozen=True)
class Played:
    partner: str
    policy: str
    deal_rate: float
    raw: float
    """The mean return, 0 to 10."""
    normalised: float
    moves: float
    """Agent moves per episode."""
    seconds: float


def play(partner: PartnerName, policy: str, episodes: int = REFERENCE_EPISODES) -> Played:
    if policy not in POLICIES:
        raise ValueError(f"unknown policy {policy!r}; known: {', '.join(POLICIES)}")
    env = DondEnv(partner=partner, oracle=policy == EXPERT)
    rng = np.random.default_rng(0)
    deals, raws, normalised, moves = [], [], [], 0
    started = time.perf_counter()
    for seed in range(episodes):
        _, info = env.reset(seed=seed)
        terminated = False
        while not terminated:
            state = info["state"]
            if policy == EXPERT:
                action = int(info["oracle_action"])
            elif policy == EXPLOIT:
                agree = state.partner_last_act in OFFER_ACTS
                action = (
                    action_index(Act.AGREE) if agree else action_index(Act.PROPOSE, state.counts)
                )
            else:
                action = int(rng.choice(np.flatnonzero(info["action_mask"])))
            _, _, terminated, _, info = env.step(action)
            moves += 1
        deals.append(info["is_success"])
        raws.append(info["return_raw"])
        normalised.append(info["return_normalised"])
    return Played(
        partner,
        policy,
        statistics.fmean(deals),
        statistics.fmean(raws),
        statistics.fmean(normalised),
        moves / episodes,
        time.perf_counter() - started,
    )


def references(env_id: str) -> list[tuple[str, float, float]]:
    """The expert's and the exploit's (policy, mean return, deal rate) on ``env_id``'s
    partner, for a results page (``TrainerDomain.references``)."""
    from rl_trainer.domains.dond import ENV_IDS

    partner = ENV_IDS[env_id]
    return [(p.policy, p.raw, p.deal_rate) for p in (play(partner, EXPERT), play(partner, EXPLOIT))]
