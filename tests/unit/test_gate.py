"""The confidence gate (``hint_server.gate``): a hint below the threshold is neutral, reason
unsure, and counted; one at or above it is as it was; the cache keeps the proposal, so the
gate is read again at each call; the student goes through the same rule."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import pytest
from pydantic import TypeAdapter

from hint_server.app import service_config
from hint_server.backends.base import BackendAnswer, BackendRequest
from hint_server.cache import MemoryCache
from hint_server.metrics import Metrics
from hint_server.service import HintService
from hint_server.settings import Settings
from hintrl_schemas import HintRequest, HintSource, UnavailableReason
from tests.helpers import RecordingBackend, distinct_requests

single = TypeAdapter(HintRequest)

SURE, UNSURE = 0.9, 0.3


class ScoringBackend(RecordingBackend):
    """A scoring backend's answers: always forward, with a probability that depends on the
    state (sure when the agent faces east, unsure otherwise)."""

    async def propose(self, batch: Sequence[BackendRequest]) -> list[BackendAnswer]:
        self.batches.append(list(batch))
        out = []
        for item in batch:
            p = SURE if item.request.state.direction == 0 else UNSURE  # type: ignore[attr-defined]
            out.append(BackendAnswer("forward", {"forward": p, "left": round(1 - p, 4)}))
        return out


def requests() -> list[HintRequest]:
    # Directions 0 and 1: one sure state, one unsure.
    return [single.validate_python(r) for r in distinct_requests(2)]


async def service_with(backend: RecordingBackend, **config: Any) -> HintService:
    settings = replace(service_config(Settings()), max_wait_s=0.01, **config)
    service = HintService(backend, MemoryCache(100), Metrics(), settings)
    await service.start()
    await service.backend_started()
    return service


def gated_count(service: HintService, source: str) -> float:
    value = service.metrics.registry.get_sample_value("hintrl_gated_total", {"source": source})
    return value or 0.0


async def test_a_hint_below_the_gate_is_unsure_and_counted_one_above_is_as_it_was() -> None:
    service = await service_with(ScoringBackend(), min_confidence=0.5)
    try:
        sure, unsure = await service.hints(requests())
        assert sure.available
        assert sure.action_name == "forward"
        assert sure.confidence == SURE
        assert sure.source is HintSource.mock
        assert not unsure.available
        assert unsure.action is None
        assert unsure.reason is UnavailableReason.unsure
        assert gated_count(service, "mock") == 1
        fallbacks = service.metrics.registry.get_sample_value(
            "hintrl_fallbacks_total", {"reason": "unsure"}
        )
        assert fallbacks == 1
        # Read from the cache, the gate holds the same.
        again = await service.hints(requests())
        assert [h.available for h in again] == [True, False]
        assert gated_count(service, "cache") == 1
    finally:
        await service.stop(1)


async def test_the_cache_keeps_the_proposal_and_a_call_may_name_its_own_gate() -> None:
    backend = ScoringBackend()
    service = await service_with(backend, min_confidence=0.5)
    try:
        await service.hints(requests())
        # Open for this call: the unsure state's cached answer is shown, not computed again.
        opened = await service.hints(requests(), min_confidence=0.0)
        assert [h.available for h in opened] == [True, True]
        assert [h.confidence for h in opened] == [SURE, UNSURE]
        assert all(h.source is HintSource.cache for h in opened)
        assert backend.prompts == 2
        # Stricter for this call: the sure one goes too.
        shut = await service.hints(requests(), min_confidence=0.95)
        assert [h.reason for h in shut] == [UnavailableReason.unsure] * 2
    finally:
        await service.stop(1)


async def test_a_gate_at_zero_changes_nothing() -> None:
    ungated = await service_with(ScoringBackend())
    zero = await service_with(ScoringBackend(), min_confidence=0.0)
    try:
        plain = await ungated.hints(requests())
        at_zero = await zero.hints(requests(), min_confidence=0.0)
        strip = ["latency_ms"]
        assert [h.model_dump(exclude=set(strip)) for h in at_zero] == [
            h.model_dump(exclude=set(strip)) for h in plain
        ]
        assert all(h.available for h in at_zero)
        assert gated_count(zero, "mock") == 0
    finally:
        await ungated.stop(1)
        await zero.stop(1)


async def test_a_hint_without_a_confidence_passes_only_an_open_gate() -> None:
    service = await service_with(RecordingBackend())  # the mock's rules: no distribution
    try:
        (open_,) = await service.hints(requests()[:1])
        assert open_.available
        assert open_.confidence is None
        (shut,) = await service.hints(requests()[:1], min_confidence=0.1)
        assert shut.reason is UnavailableReason.unsure
    finally:
        await service.stop(1)


@pytest.mark.parametrize(
    ("header", "status"),
    [("0.95", 200), ("1.5", 422), ("-0.1", 422), ("nan", 422), ("x", 422)],
)
async def test_the_gate_header_is_read_and_checked(
    make_client: Any, header: str, status: int
) -> None:
    async with make_client(Settings(), backend=ScoringBackend()) as client:
        body = {"requests": distinct_requests(1)}
        response = await client.post("/v1/hints", json=body, headers={"x-min-confidence": header})
        assert response.status_code == status
        if status == 422:  # the one error envelope, naming the header
            error = response.json()["error"]
            assert error["type"] == "invalid_request"
            assert "x-min-confidence" in str(error["param"]).lower()
        if status == 200:
            (hint,) = response.json()["hints"]
            assert hint["available"] is False
            assert hint["reason"] == "unsure"
            ungated = (await client.post("/v1/hints", json=body)).json()["hints"][0]
            assert ungated["available"] is True
            assert ungated["confidence"] == SURE
