"""Where hints come from, behind one interface: each yields the server's ``Hint`` objects.

- ``oracle``: the BabyAI bot's next action (computed inside each env, see ``HintInfo``);
- ``noisy``: the oracle, replaced with probability q by another action (robustness);
- ``random``: a uniformly random action;
- ``llm``: the hint server over HTTP (``HintClient``), which never raises.

``none`` (the baseline) has no source: the trainer does not wrap the env at all.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from hintrl_schemas import Hint, HintSource, UnavailableReason
from hintrl_schemas.domains.minigrid import ACTIONS
from rl_trainer.client import HintClient
from rl_trainer.minigrid_env import hint_request


@dataclass(frozen=True)
class HintQuery:
    """One env's state at a step where a hint is due."""

    env_index: int
    observation: dict[str, Any]
    """This env's observation (image and direction)."""
    mission: str
    history: tuple[str, ...]
    """The last p actions, oldest first."""
    oracle_action: int | None
    """The bot's next action, when the env was made with the oracle."""


class HintProvider(Protocol):
    needs_oracle: bool
    """Whether the envs must compute the bot's action at every step."""

    def hints(self, queries: Sequence[HintQuery]) -> list[Hint]:
        """One hint per query, in order; never raises."""


def _hint(action: int, source: HintSource) -> Hint:
    return Hint(
        action=action, action_name=ACTIONS[action], available=True, source=source, confidence=1.0
    )


class OracleHints:
    needs_oracle = True

    def hints(self, queries: Sequence[HintQuery]) -> list[Hint]:
        out = []
        for q in queries:
            if q.oracle_action is None:
                out.append(Hint.neutral(UnavailableReason.backend_error))
            else:
                out.append(_hint(q.oracle_action, HintSource.oracle))
        return out


class NoisyOracleHints:
    """The oracle, but with probability ``q`` another action, drawn uniformly."""

    needs_oracle = True

    def __init__(self, q: float, seed: int) -> None:
        if not 0 <= q <= 1:
            raise ValueError(f"the noise q must be in [0, 1], got {q}")
        self.q = q
        self._rng = np.random.default_rng(seed)
        self._oracle = OracleHints()

    def hints(self, queries: Sequence[HintQuery]) -> list[Hint]:
        out = []
        for hint in self._oracle.hints(queries):
            if hint.action is not None and self._rng.random() < self.q:
                wrong = int(self._rng.integers(len(ACTIONS) - 1))
                wrong += wrong >= hint.action  # any action but the oracle's
                hint = _hint(wrong, HintSource.noisy)
            out.append(hint)
        return out


class RandomHints:
    needs_oracle = False

    def __init__(self, seed: int) -> None:
        self._rng = np.random.default_rng(seed)

    def hints(self, queries: Sequence[HintQuery]) -> list[Hint]:
        return [_hint(int(self._rng.integers(len(ACTIONS))), HintSource.random) for _ in queries]


class ServerHints:
    """The hint server: one batched request per call for every query that is due."""

    needs_oracle = False

    def __init__(
        self, client: HintClient, *, options: dict[str, str], deadline_ms: int | None
    ) -> None:
        self.client = client
        self.options = options
        self.deadline_ms = deadline_ms

    def hints(self, queries: Sequence[HintQuery]) -> list[Hint]:
        if self.client.resting():
            return self.client.skip(len(queries))
        requests = [
            hint_request(
                q.observation,
                q.mission,
                history=q.history,
                options=self.options,
                deadline_ms=self.deadline_ms,
            )
            for q in queries
        ]
        return self.client.hints(requests)
