"""Where hints come from, behind one interface: each yields the server's ``Hint`` objects.

- ``oracle``: the domain's oracle (computed inside each env, ``info["oracle_action"]``);
- ``noisy``: the oracle, replaced with probability q by another legal action (robustness);
- ``random``: a uniformly random legal action;
- ``llm``: the hint server over HTTP (``HintClient``), which never raises.

``none`` (the baseline) has no source: the trainer does not wrap the env at all.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from hintrl_schemas import Hint, HintSource, UnavailableReason
from rl_trainer.core.client import HintClient
from rl_trainer.domains.base import wire_request


@dataclass(frozen=True)
class HintQuery:
    """One env's state at a step where a hint is due."""

    env_index: int
    domain: str
    """The wire domain name."""
    state: dict[str, Any]
    """This env's state as the wire carries it (the domain's ``state_of``)."""
    goal: str
    history: tuple[str, ...]
    """The last p actions, oldest first."""
    oracle_action: int | None
    """The oracle's next action, when the env was made with the oracle and it has one."""
    action_mask: np.ndarray | None = None
    """The legal actions, for domains with action masks; None when all are legal."""

    def legal(self, n_actions: int) -> np.ndarray:
        """The indices of the legal actions."""
        if self.action_mask is None:
            return np.arange(n_actions)
        return np.flatnonzero(self.action_mask)


class HintProvider(Protocol):
    needs_oracle: bool
    """Whether the envs must compute the oracle's action at every step."""

    def hints(self, queries: Sequence[HintQuery]) -> list[Hint]:
        """One hint per query, in order; never raises."""


class _Local:
    """The sources computed in the trainer: they name actions by the domain's names."""

    def __init__(self, actions: Sequence[str]) -> None:
        self.actions = tuple(actions)

    def _hint(self, action: int, source: HintSource) -> Hint:
        return Hint(
            action=action,
            action_name=self.actions[action],
            available=True,
            source=source,
            confidence=1.0,
        )


class OracleHints(_Local):
    needs_oracle = True

    def hints(self, queries: Sequence[HintQuery]) -> list[Hint]:
        out = []
        for q in queries:
            if q.oracle_action is None:
                out.append(Hint.neutral(UnavailableReason.backend_error))
            else:
                out.append(self._hint(q.oracle_action, HintSource.oracle))
        return out


class _Drawn(_Local):
    """A local source that draws from its own RNG, which a checkpoint keeps."""

    def __init__(self, actions: Sequence[str], seed: int) -> None:
        super().__init__(actions)
        self._rng = np.random.default_rng(seed)

    def state_dict(self) -> dict[str, Any]:
        return {"rng": self._rng.bit_generator.state}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self._rng.bit_generator.state = dict(state["rng"])


class NoisyOracleHints(_Drawn):
    """The oracle, but with probability ``q`` another legal action, drawn uniformly."""

    needs_oracle = True

    def __init__(self, actions: Sequence[str], q: float, seed: int) -> None:
        if not 0 <= q <= 1:
            raise ValueError(f"the noise q must be in [0, 1], got {q}")
        super().__init__(actions, seed)
        self.q = q
        self._oracle = OracleHints(actions)

    def hints(self, queries: Sequence[HintQuery]) -> list[Hint]:
        out = []
        for query, hint in zip(queries, self._oracle.hints(queries), strict=True):
            if hint.action is not None and self._rng.random() < self.q:
                others = [a for a in query.legal(len(self.actions)) if a != hint.action]
                if others:
                    hint = self._hint(int(self._rng.choice(others)), HintSource.noisy)
            out.append(hint)
        return out


class RandomHints(_Drawn):
    needs_oracle = False

    def hints(self, queries: Sequence[HintQuery]) -> list[Hint]:
        return [
            self._hint(int(self._rng.choice(q.legal(len(self.actions)))), HintSource.random)
            for q in queries
        ]


class ServerHints:
    """The hint server: one batched request per call for every query that is due.

    ``options`` holds only the prompt options the user set; the server's defaults for the
    domain fill in the rest.
    """

    needs_oracle = False

    def __init__(
        self, client: HintClient, *, options: dict[str, str], deadline_ms: int | None
    ) -> None:
        self.client = client
        self.options = options
        self.deadline_ms = deadline_ms

    def state_dict(self) -> dict[str, Any]:
        """The client's counts (the ledger's inputs), for a checkpoint; not its near cache
        or its breakers, which a resumed run builds afresh."""
        return {"client": self.client.stats.state_dict()}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.client.stats.load_state_dict(state["client"])

    def hints(self, queries: Sequence[HintQuery]) -> list[Hint]:
        if self.client.resting() and self.client.near is None:
            # Nothing would be sent and nothing is kept: the requests need not be built.
            return self.client.skip(len(queries))
        requests = [
            wire_request(
                q.domain,
                q.state,
                q.goal,
                history=q.history,
                options=self.options,
                deadline_ms=self.deadline_ms,
            )
            for q in queries
        ]
        return self.client.hints(requests)
