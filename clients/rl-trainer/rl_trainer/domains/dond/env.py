"""Deal-or-No-Deal as a single-agent Gymnasium env: the agent negotiates with a chosen partner.

Each episode draws a scenario (seeded, or from a list such as a scenario file), then the
agent and the partner take turns, who opens drawn by the seed unless ``agent_starts`` is
set; ten turns are counted over both agents' moves. The action is one flat ``Discrete``
(``hintrl_schemas.domains.dond.ACTIONS``), masked by the counts and the turn state through
``action_masks()`` (what sb3-contrib's MaskablePPO calls) and ``info["action_mask"]``.

- An agreement — the agent's AGREE to the partner's offer, or the partner's AGREE to the
  agent's — pays the agent the value of its share (0 to 10) and ends the episode with
  ``info["is_success"] = True``. END, running out of turns, or an illegal action pays 0.
- The last step's info holds ``return_raw``, ``return_normalised`` (the raw return over the
  best deal the partner would accept or offer in this episode's turns, given who opened)
  and ``deal`` (the agent's share or None).
- The observation is 22 values in [0, 1], under ``"negotiation"``: the thesis's 18 (the
  counts ÷ 4, my values ÷ 10, the partner's values ÷ 10 (zeros unless
  ``reveal_partner_values``), the partner's last act one-hot (zeros before it has moved), its
  last offer to me ÷ the counts, and the turns remaining ÷ ``max_turns``, 10 by default),
  then my own last offer ÷ the counts and whether I have made one. The thesis left my last
  offer out, yet INSIST repeats it and the partner answers it: without it the state is not
  Markov (two histories with the same 18 values call for different acts).
- ``info["state"]`` is the ``NegotiationState`` at the agent's move (what a hint request
  needs); with ``oracle=True``, ``info["oracle_action"]`` is the expert's action.

>>> env = DondEnv(partner="heuristic", agent_starts=True, oracle=True)
>>> obs, info = env.reset(seed=3)
>>> obs["negotiation"].shape, int(info["action_mask"].sum()) == len(legal_actions(info["state"]))
((22,), True)
>>> obs, reward, terminated, truncated, info = env.step(info["oracle_action"])
>>> terminated, info["is_success"], reward == info["return_raw"] > 0
(True, True, True)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hintrl_schemas.domains.dond import (
    ACTS,
    MAX_COUNT,
    MAX_TURNS,
    N_ACTIONS,
    OFFER_ACTS,
    TOTAL_VALUE,
    Act,
    Allocation,
    NegotiationState,
    action_mask,
    decode_action,
    legal_actions,
    worth,
)
from rl_trainer.domains.dond.partners import (
    THESIS_HORIZON,
    Horizon,
    Partner,
    PartnerName,
    PartnerView,
    expert_action,
    make_partner,
)
from rl_trainer.domains.dond.scenarios import Scenario, check_scenario, sample_scenario

THESIS_OBSERVATION_SIZE = 18
"""The thesis's observation; ours appends my last offer (3) and whether there is one (1)."""
OBSERVATION_SIZE = THESIS_OBSERVATION_SIZE + 4


def observe(
    state: NegotiationState, partner_values: Allocation | None, max_turns: int = MAX_TURNS
) -> np.ndarray:
    """The 22 observation values of a state (partner values None: not revealed)."""
    out = np.zeros(OBSERVATION_SIZE, dtype=np.float32)
    out[0:3] = np.asarray(state.counts) / MAX_COUNT
    out[3:6] = np.asarray(state.my_values) / TOTAL_VALUE
    if partner_values is not None:
        out[6:9] = np.asarray(partner_values) / TOTAL_VALUE
    if state.partner_last_act is not None:
        out[9 + ACTS.index(state.partner_last_act)] = 1.0
    if state.partner_offer is not None:
        out[14:17] = np.asarray(state.partner_offer) / np.asarray(state.counts)
    out[17] = state.turns_remaining / max_turns
    if state.my_last_offer is not None:
        out[18:21] = np.asarray(state.my_last_offer) / np.asarray(state.counts)
        out[21] = 1.0
    return out


class DondEnv(gym.Env[dict[str, Any], Any]):
    metadata = {"render_modes": ["ansi"]}  # noqa: RUF012 - gymnasium declares it so

    def __init__(
        self,
        *,
        partner: PartnerName = "heuristic",
        scenarios: Sequence[Scenario] | None = None,
        agent_starts: bool | None = None,
        reveal_partner_values: bool = False,
        oracle: bool = False,
        max_turns: int = MAX_TURNS,
        render_mode: str | None = None,
    ) -> None:
        if max_turns < 1:
            raise ValueError(f"max_turns must be at least 1, got {max_turns}")
        for scenario in scenarios or ():
            check_scenario(scenario)
        self.partner_name: PartnerName = partner
        self.scenarios = tuple(scenarios) if scenarios is not None else None
        if self.scenarios == ():
            raise ValueError("scenarios must not be empty")
        self.agent_starts = agent_starts
        self.reveal_partner_values = reveal_partner_values
        self.oracle = oracle
        self.max_turns = max_turns
        self.render_mode = render_mode
        self.observation_space = spaces.Dict(
            {"negotiation": spaces.Box(0.0, 1.0, (OBSERVATION_SIZE,), dtype=np.float32)}
        )
        self.action_space = spaces.Discrete(N_ACTIONS)
        self.scenario = Scenario((1, 1, 1), (0, 0, 0), (0, 0, 0))
        self.partner: Partner = make_partner(partner, self.scenario, max_turns=max_turns)
        self.horizon = THESIS_HORIZON
        self._state = NegotiationState((1, 1, 1), (0, 0, 0), None, None, None, 0)
        self._done = True

    # Gymnasium -------------------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """``options={"scenario": Scenario}`` plays that scenario instead of drawing one."""
        super().reset(seed=seed)
        rng = self.np_random
        chosen = (options or {}).get("scenario")
        if chosen is not None:
            check_scenario(chosen)
            self.scenario = chosen
        elif self.scenarios is not None:
            self.scenario = self.scenarios[int(rng.integers(len(self.scenarios)))]
        else:
            self.scenario = sample_scenario(rng)
        self.partner = make_partner(self.partner_name, self.scenario, max_turns=self.max_turns)
        starts = bool(rng.integers(2)) if self.agent_starts is None else self.agent_starts
        self.horizon = Horizon.of(self.max_turns, agent_starts=starts)
        self._state = NegotiationState(
            self.scenario.counts, self.scenario.my_values, None, None, None, self.max_turns
        )
        self._done = False
        if not starts:
            ended = self._partner_moves(None, None)
            assert ended is None, "a partner cannot end a negotiation before it starts"
        return self._observation(), self._info()

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        if self._done:
            raise RuntimeError("the episode is over: call reset()")
        index = int(action)
        state = self._state
        if index not in legal_actions(state):
            return self._finish(None, illegal=True)
        act, allocation = decode_action(index)
        if act is Act.END:
            return self._finish(None)
        if act is Act.AGREE:
            return self._finish(state.partner_offer)
        offer = allocation if act is Act.PROPOSE else state.my_last_offer
        self._state = NegotiationState(
            state.counts,
            state.my_values,
            state.partner_last_act,
            state.partner_offer,
            offer if offer is not None else state.my_last_offer,
            state.turns_remaining - 1,
        )
        if self._state.turns_remaining == 0:
            return self._finish(None)
        outcome = self._partner_moves(act, offer if act in OFFER_ACTS else None)
        if outcome is not None:
            return outcome
        return self._observation(), 0.0, False, False, self._info()

    def action_masks(self) -> np.ndarray:
        return np.asarray(action_mask(self._state), dtype=bool)

    def render(self) -> str | None:
        s, state = self.scenario, self._state
        return (
            f"counts={s.counts} mine={s.my_values} partner={s.partner_values} "
            f"partner_act={state.partner_last_act} partner_offer={state.partner_offer} "
            f"my_offer={state.my_last_offer} turns={state.turns_remaining}"
        )

    # The game --------------------------------------------------------------------------------

    def _partner_moves(
        self, agent_act: Act | None, agent_offer: Allocation | None
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]] | None:
        """The partner's move; the step's outcome when it ends the episode."""
        state = self._state
        move = self.partner.respond(
            PartnerView(agent_act, agent_offer, state.turns_remaining), self.np_random
        )
        if move.act is Act.AGREE:
            # The agent is paid its own proposal: the partner accepted it.
            assert agent_offer is not None, "a partner agreed to no offer"
            return self._finish(agent_offer)
        if move.act is Act.END:
            return self._finish(None)
        offered = move.offer_to_agent if move.act in OFFER_ACTS else state.partner_offer
        self._state = NegotiationState(
            state.counts,
            state.my_values,
            move.act,
            offered,
            state.my_last_offer,
            state.turns_remaining - 1,
        )
        if self._state.turns_remaining == 0:
            return self._finish(None)
        return None

    def _finish(
        self, deal: Allocation | None, *, illegal: bool = False
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        self._done = True
        raw = float(worth(self.scenario.my_values, deal)) if deal is not None else 0.0
        best = self.partner.best_deal_value(self.horizon)
        info = self._info()
        info.update(
            is_success=deal is not None,
            deal=deal,
            return_raw=raw,
            return_normalised=raw / best if best > 0 else float(deal is not None),
            illegal_action=illegal,
        )
        return self._observation(), raw, True, False, info

    def _observation(self) -> dict[str, np.ndarray]:
        revealed = self.scenario.partner_values if self.reveal_partner_values else None
        return {"negotiation": observe(self._state, revealed, self.max_turns)}

    def _info(self) -> dict[str, Any]:
        info: dict[str, Any] = {
            "action_mask": self.action_masks(),
            "is_success": False,
            "state": self._state,
        }
        if self.oracle and not self._done:
            info["oracle_action"] = expert_action(self._state, self.scenario, self.partner)
        return info
