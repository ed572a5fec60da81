"""The mock backend: deterministic rule-based answers with settable latency and faults.

For tests, load runs and development without a model. Its answers come from each domain's
rule (``hint_server.domains``); its faults are drawn from a seeded generator, so a run with
the same seed and the same calls fails the same way.
"""

from __future__ import annotations

import asyncio
import random
from collections.abc import Mapping, Sequence
from typing import Any

from hint_server.backends.base import BackendAnswer, BackendRequest
from hint_server.domains import server_domain
from hintrl_schemas import HintSource

MALFORMED_ANSWER = "I think the agent should probably explore a bit"


class MockBackendError(RuntimeError):
    """An injected backend failure."""


class MockBackend:
    model_id = "mock-rules-v1"
    source = HintSource.mock
    needs_prompt = False

    def __init__(
        self,
        *,
        latency_ms: float = 0.0,
        failure_rate: float = 0.0,
        malformed_rate: float = 0.0,
        seed: int = 0,
        ready_gate: asyncio.Event | None = None,
    ) -> None:
        self.latency_s = latency_ms / 1000
        self.failure_rate = failure_rate
        self.malformed_rate = malformed_rate
        self._rng = random.Random(seed)
        self._ready_gate = ready_gate
        self._ready = False

    @property
    def decoding(self) -> Mapping[str, Any]:
        return {}

    @property
    def ready(self) -> bool:
        return self._ready

    async def start(self) -> None:
        if self._ready_gate is not None:
            await self._ready_gate.wait()
        self._ready = True

    async def propose(self, batch: Sequence[BackendRequest]) -> list[BackendAnswer]:
        if self.latency_s:
            await asyncio.sleep(self.latency_s)
        if self.failure_rate and self._rng.random() < self.failure_rate:
            raise MockBackendError("injected backend failure")
        answers = []
        for item in batch:
            if self.malformed_rate and self._rng.random() < self.malformed_rate:
                answers.append(BackendAnswer(MALFORMED_ANSWER))
            else:
                rule = server_domain(item.domain.name).mock_rule
                answers.append(BackendAnswer(rule(item.request)))
        return answers

    async def close(self) -> None:
        self._ready = False

    def count_tokens(self, text: str) -> int | None:
        return None
