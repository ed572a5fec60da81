"""Test doubles and request builders shared by the suites."""

from __future__ import annotations

import asyncio
import json
from collections.abc import Mapping, Sequence
from typing import Any

from hint_server.backends import BackendAnswer, BackendRequest, MockBackend
from hintrl_schemas.domains.minigrid import EXAMPLE_REQUEST
from rl_trainer.core.local_server import free_port

PINNED_OPTIONS = {"encoding": "ascii", "prompting": "zero_shot", "abstraction": "primitive"}


def minigrid_request(**changes: Any) -> dict[str, Any]:
    """The example request (a red ball ahead-left), with top-level fields replaced."""
    request: dict[str, Any] = json.loads(json.dumps(EXAMPLE_REQUEST))  # no shared inner lists
    # Pinned, not the shipped defaults (which hint-eval chooses): the tests built on this
    # request check primitive answers and a golden cache key.
    request["options"] = dict(PINNED_OPTIONS)
    request.update(changes)
    return request


def distinct_requests(n: int, **changes: Any) -> list[dict[str, Any]]:
    """``n`` requests with different states (a ball at a different cell each)."""
    out = []
    for i in range(n):
        image = [[[1, 0, 0] for _ in range(7)] for _ in range(7)]
        image[i % 7][(i // 7) % 6] = [6, (i // 42) % 6, 0]
        out.append(minigrid_request(state={"image": image, "direction": i % 4}, **changes))
    return out


class RecordingBackend(MockBackend):
    """The mock's rules, recording each batch; optionally held at a gate or failing, and
    asking for rendered prompts as a model backend does (``needs_prompt``)."""

    def __init__(
        self,
        *,
        gate: asyncio.Event | None = None,
        ready_gate: asyncio.Event | None = None,
        fail: bool = False,
        answers: Mapping[int, str] | None = None,
        model_id: str = "recording-v1",
        needs_prompt: bool = False,
    ) -> None:
        super().__init__(ready_gate=ready_gate)
        self.model_id = model_id
        self.needs_prompt = needs_prompt
        self.batches: list[list[BackendRequest]] = []
        self.gate = gate
        self.fail = fail
        self.answers = dict(answers or {})
        self.started = asyncio.Event()
        self.finished = asyncio.Event()

    @property
    def prompts(self) -> int:
        return sum(len(b) for b in self.batches)

    async def propose(self, batch: Sequence[BackendRequest]) -> list[BackendAnswer]:
        self.batches.append(list(batch))
        self.started.set()
        try:
            if self.gate is not None:
                await self.gate.wait()
            if self.fail:
                raise RuntimeError("backend down")
            answers = await super().propose(batch)
            return [
                BackendAnswer(self.answers[i]) if i in self.answers else a
                for i, a in enumerate(answers)
            ]
        finally:
            self.finished.set()


def failing_render(monkeypatch: Any, goal: str) -> None:
    """Make rendering raise for Minigrid requests with this goal: a server bug that only a
    state that validates can reach."""
    from hint_server.domains.minigrid import MinigridDomain

    encode = MinigridDomain.encode

    def broken(self: MinigridDomain, request: Any) -> str:
        if request.goal == goal:
            raise IndexError("an encoder bug")
        return encode(self, request)

    monkeypatch.setattr(MinigridDomain, "encode", broken)


__all__ = [
    "RecordingBackend",
    "distinct_requests",
    "failing_render",
    "free_port",
    "minigrid_request",
]
