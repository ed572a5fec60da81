"""Deal-or-No-Deal on the trainer's side: the negotiation env against a chosen partner, the
expert as oracle, the wire state of an observation, and the policy's features.

The env ids name the partner: ``DoND-value-aware-v0`` (the default), ``DoND-heuristic-v0``
(the thesis's, which "propose, then AGREE" exploits), ``DoND-bargainer-v0`` and
``DoND-random-v0``. The observation is the thesis's 18 values and my last offer (22,
``negotiation``) plus
``wire``, the same state as exact integers for the hint request, which the policy's features
leave out. The hint enters as the thesis's structured features with ``--hint-encoding
structured``: the act one-hot (5), the proposal (3) and the confidence (1) in ``hint``, and
the availability in ``hint_available``; the policy sees the proposal ÷ the counts, and a
proposal beyond the counts as no hint at all. The one-hot over the 129 actions and the index
serve too.

>>> from hintrl_schemas.domains.dond import Act, action_index, legal_actions
>>> from rl_trainer.domains.dond.dataset import state_json
>>> env = make_env("DoND-heuristic-v0", oracle=True)
>>> obs, info = env.reset(seed=0)
>>> sorted(obs), obs["negotiation"].shape, info["oracle_action"] in legal_actions(info["state"])
(['negotiation', 'wire'], (22,), True)
>>> single = {k: v[None] for k, v in obs.items()}
>>> state_of(single, 0) == state_json(info["state"])
True
>>> StructuredHints(ACTIONS).encode([action_index(Act.PROPOSE, (1, 0, 2)), None]).tolist()[0]
[1.0, 0.0, 0.0, 0.0, 0.0, 0.25, 0.0, 0.5, 1.0]
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hintrl_schemas.domains.dond import (
    ACTIONS,
    ACTS,
    MAX_COUNT,
    TOTAL_VALUE,
    NegotiationState,
    decode_action,
)
from rl_trainer.domains.base import (
    DEFAULT_HINT_ENCODERS,
    EnvSettings,
    HintEncoderFactory,
    TrainerDomain,
)
from rl_trainer.domains.dond.env import DondEnv
from rl_trainer.domains.dond.partners import PARTNERS, PartnerName

if TYPE_CHECKING:
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
ENV_IDS: Mapping[str, PartnerName] = {f"DoND-{p}-v0": p for p in PARTNERS}
WIRE_SIZE = 14
"""counts (3), my values (3), the partner's last act (1), its offer (3), my last offer (3),
the turns remaining (1); -1 where there is none."""
STRUCTURED_SIZE = 9
"""The structured hint without its availability: act (5), proposal (3), confidence (1)."""


def owns_env(env_id: str) -> bool:
    return env_id in ENV_IDS


def wire_values(state: NegotiationState) -> np.ndarray:
    none = [-1, -1, -1]
    act = -1 if state.partner_last_act is None else ACTS.index(state.partner_last_act)
    return np.array(
        [
            *state.counts,
            *state.my_values,
            act,
            *(state.partner_offer or none),
            *(state.my_last_offer or none),
            state.turns_remaining,
        ],
        dtype=np.int64,
    )


class WireObservation(
    gym.Wrapper[dict[str, Any], Any, dict[str, Any], Any], gym.utils.RecordConstructorArgs
):
    """Adds ``wire``: the state at the agent's move as exact integers, from the info."""

    def __init__(self, env: gym.Env[dict[str, Any], Any]) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        super().__init__(env)
        assert isinstance(env.observation_space, spaces.Dict)
        self.observation_space = spaces.Dict(
            {
                **env.observation_space.spaces,
                "wire": spaces.Box(-1, TOTAL_VALUE, (WIRE_SIZE,), dtype=np.int64),
            }
        )

    def reset(self, **kwargs: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        return {**obs, "wire": wire_values(info["state"])}, info

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return {**obs, "wire": wire_values(info["state"])}, reward, terminated, truncated, info

    def action_masks(self) -> np.ndarray:
        env = self.env.unwrapped
        assert isinstance(env, DondEnv)
        return env.action_masks()


def make_env(env_id: str, *, oracle: bool = False) -> gym.Env[Any, Any]:
    if env_id not in ENV_IDS:
        raise ValueError(f"unknown DoND env {env_id!r} (known: {', '.join(ENV_IDS)})")
    return WireObservation(DondEnv(partner=ENV_IDS[env_id], oracle=oracle))


def env_factory(settings: EnvSettings) -> gym.Env[Any, Any]:
    return make_env(settings.env_id, oracle=settings.oracle)


def state_of(obs: Mapping[str, np.ndarray], i: int) -> dict[str, Any]:
    """The wire ``state`` of env ``i`` (``hintrl_schemas.domains.dond.DondState``)."""
    w = [int(x) for x in obs["wire"][i]]

    def offer(values: list[int]) -> list[int] | None:
        return None if values[0] < 0 else values

    return {
        "counts": w[0:3],
        "my_values": w[3:6],
        "partner_last_act": None if w[6] < 0 else ACTS[w[6]].value,
        "partner_offer": offer(w[7:10]),
        "my_last_offer": offer(w[10:13]),
        "turns_remaining": w[13],
    }


def goal_of(info: Mapping[str, Any]) -> str:
    return ""


class StructuredHints:
    """The thesis's hint features: the act one-hot (5), the proposal ÷ 4 (3, zeros for any
    act but PROPOSE; the policy's features divide it by the counts instead) and the
    confidence (1), all zeros for no hint. The confidence is the ``Hint``'s (a scoring
    backend's probability of its answer, or the confidence a generated answer states; 1 for
    the trainer's own sources), and 1 where a source gives none, so that a shown hint is
    never mistaken for no hint."""

    def __init__(self, actions: Sequence[str]) -> None:
        assert tuple(actions) == ACTIONS, "structured hints are DoND's"
        self.space: spaces.Space[Any] = spaces.Box(0.0, 1.0, (STRUCTURED_SIZE,), np.float32)

    def encode(self, shown: Sequence[int | None]) -> np.ndarray:
        return self.encode_confident(shown, [None] * len(shown))

    def encode_confident(
        self, shown: Sequence[int | None], confidence: Sequence[float | None]
    ) -> np.ndarray:
        out = np.zeros((len(shown), STRUCTURED_SIZE), dtype=np.float32)
        for row, index, p in zip(out, shown, confidence, strict=True):
            if index is None or not 0 <= index < len(ACTIONS):
                continue
            act, allocation = decode_action(index)
            row[ACTS.index(act)] = 1.0
            if allocation is not None:
                row[5:8] = np.asarray(allocation) / MAX_COUNT
            row[8] = 1.0 if p is None else min(max(float(p), 0.0), 1.0)
        return out

    def neutral(self) -> np.ndarray:
        return np.zeros(STRUCTURED_SIZE, dtype=np.float32)


HINT_ENCODERS: Mapping[str, HintEncoderFactory] = {
    **DEFAULT_HINT_ENCODERS,
    "structured": StructuredHints,
}


@cache
def features_extractor() -> type[BaseFeaturesExtractor]:
    """The policy's input: the 22 observation values and, with hints, the hint's features
    and availability (22 + 10 with structured hints; the thesis's 18 + 10). ``wire`` is left
    out.
    Built on first use, so that torch is imported only with a model."""
    import torch
    from stable_baselines3.common.preprocessing import get_flattened_obs_dim
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

    class DondFeatures(BaseFeaturesExtractor):
        def __init__(self, observation_space: spaces.Dict) -> None:
            hinted = "hint" in observation_space.spaces
            hint_dim = get_flattened_obs_dim(observation_space["hint"]) + 1 if hinted else 0
            size = get_flattened_obs_dim(observation_space["negotiation"])
            super().__init__(observation_space, size + hint_dim)
            self.hinted = hinted
            self.structured = hinted and observation_space["hint"].shape == (STRUCTURED_SIZE,)

        def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
            negotiation = observations["negotiation"].float()
            if not self.hinted:
                return negotiation
            hint = observations["hint"].float().flatten(1)
            available = observations["hint_available"].float().flatten(1)
            if self.structured:
                counts = negotiation[:, 0:3] * MAX_COUNT
                proposal = hint[:, 5:8] * MAX_COUNT
                # A proposal beyond the counts is an illegal hint: no hint at all.
                legal = (proposal <= counts + 1e-4).all(dim=1, keepdim=True).float()
                share = proposal / counts.clamp(min=1.0)
                hint = torch.cat([hint[:, 0:5], share, hint[:, 8:9]], dim=1) * legal
                available = available * legal
            return torch.cat([negotiation, hint, available], dim=1)

    return DondFeatures


@dataclass(frozen=True)
class DondEvalOptions:
    """hint-eval's options for DoND (``EvalArgs`` fields of the same names)."""

    dond_dataset: Path | None = None
    """A file written by dond-dataset; unset: its 100 default contexts, built here."""
    dond_contexts: int | None = None
    """Only the first N contexts (a slow model's partial run)."""


DOMAIN = TrainerDomain(
    name="dond",
    actions=ACTIONS,
    default_env="DoND-value-aware-v0",
    owns_env=owns_env,
    env_factory=env_factory,
    state_of=state_of,
    goal_of=goal_of,
    features_extractor=features_extractor,
    has_action_masks=True,
    wire_only_keys=("wire",),
    hint_encoders=HINT_ENCODERS,
    graded_return=True,
    evaluator="rl_trainer.domains.dond.evaluate:run_dond",
    references="rl_trainer.domains.dond.references:references",
    results_section=(
        "Deal-or-No-Deal (thesis section 5.3.2)",
        "The thesis reports learning curves only (its Figures 5.8 and 5.9): limited gains "
        "from LLM hints, moderate cadences on par with the baseline, frequent hints neutral "
        "or mildly distracting. Success here is a deal; the return is the deal's worth to "
        "the agent (0 to 10). The thesis's heuristic partner (DoND-heuristic-v0) counters "
        "every refused offer with one of each item, whatever its values, so 'propose, then "
        "AGREE' takes 6.2 points with a deal every time, and every agent trained against it "
        "learnt that, whatever its hints: those runs cannot tell hint sources apart. The "
        "results' partner is DoND-value-aware-v0: the same acceptance (0.55 of its maximum, "
        "0.5 after an INSIST), but a counter-offer that keeps the cheapest share worth 0.8 "
        "to it. The yardsticks: the expert knows the partner's values and rule; 'propose, "
        "then AGREE' asks for everything and takes the counter-offer (1,000 seeded "
        "scenarios each). The observation adds the agent's own last offer to the thesis's "
        "18 values (runs before commit f37c4d5 lack it).",
    ),
    eval_options=DondEvalOptions,
)


__all__ = ["DOMAIN", "ENV_IDS", "StructuredHints", "make_env", "state_of", "wire_values"]
