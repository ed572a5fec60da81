from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator, Mapping
from dataclasses import replace

import pytest
from pydantic import TypeAdapter

from hint_server.app import service_config
from hint_server.cache import HintCache, MemoryCache
from hint_server.metrics import Metrics
from hint_server.service import HintService, InvalidRequest, Overloaded
from hint_server.settings import Settings
from hintrl_schemas import HintRequest, HintSource, UnavailableReason
from tests.helpers import RecordingBackend, distinct_requests, failing_render, minigrid_request

single = TypeAdapter(HintRequest)


def models(requests: list[dict[str, object]]) -> list[HintRequest]:
    return [single.validate_python(r) for r in requests]


def counter(service: HintService, name: str, **labels: str) -> float:
    value = service.metrics.registry.get_sample_value(name, labels or None)
    return value or 0.0


@pytest.fixture
async def make_service() -> AsyncIterator[object]:
    services: list[HintService] = []

    async def factory(
        backend: RecordingBackend,
        *,
        wait_ready: bool = True,
        cache: HintCache | None = None,
        **config: float,
    ) -> HintService:
        service = HintService(
            backend,
            cache or MemoryCache(1000),
            Metrics(),
            replace(service_config(Settings()), **{"max_wait_s": 0.01, **config}),  # type: ignore[arg-type]
        )
        await service.start()
        services.append(service)
        if wait_ready:
            await service.backend_started()
        return service

    yield factory
    for service in services:
        await service.stop(1)


async def test_concurrent_requests_make_one_backend_call(make_service: object) -> None:
    backend = RecordingBackend()
    service: HintService = await make_service(backend)  # type: ignore[operator]
    requests = models(distinct_requests(12))
    answered = await asyncio.gather(*(service.hints([r]) for r in requests))
    assert [len(b) for b in backend.batches] == [12]
    assert all(h.source is HintSource.mock and h.available for (h,) in answered)
    assert counter(service, "hintrl_backend_batch_size_sum") == 12


async def test_duplicates_make_one_prompt_and_the_second_visit_hits(make_service: object) -> None:
    backend = RecordingBackend()
    service: HintService = await make_service(backend)  # type: ignore[operator]
    same = models([minigrid_request(), minigrid_request(deadline_ms=900)])
    first, again = await asyncio.gather(service.hints(same), service.hints(same[:1]))
    assert backend.prompts == 1
    assert [h.action_name for h in [*first, *again]] == ["forward"] * 3
    (hit,) = await service.hints(same[:1])
    assert hit.source is HintSource.cache
    assert backend.prompts == 1
    assert counter(service, "hintrl_cache_lookups_total", result="hit") == 1


async def test_a_failing_backend_answers_every_waiter_and_caches_nothing(
    make_service: object,
) -> None:
    backend = RecordingBackend(fail=True)
    service: HintService = await make_service(backend)  # type: ignore[operator]
    requests = models(distinct_requests(5))
    hints = await service.hints(requests)
    assert all(not h.available and h.reason is UnavailableReason.backend_error for h in hints)
    assert all(h.action is None and h.source is HintSource.fallback for h in hints)
    await service.hints(requests)
    assert backend.prompts == 10  # nothing was cached
    assert counter(service, "hintrl_backend_errors_total") == 2
    assert counter(service, "hintrl_fallbacks_total", reason="backend_error") == 10


async def test_a_request_that_cannot_be_rendered_fails_alone_and_is_counted(
    make_service: object, monkeypatch: pytest.MonkeyPatch
) -> None:
    failing_render(monkeypatch, "explode")
    backend = RecordingBackend(needs_prompt=True)
    service: HintService = await make_service(backend)  # type: ignore[operator]
    good = distinct_requests(2)
    bad = {**good[0], "goal": "explode"}
    first, broken, second = await service.hints(models([good[0], bad, good[1]]))
    assert broken.reason is UnavailableReason.backend_error
    assert broken.action is None
    assert first.available
    assert second.available
    assert backend.prompts == 2  # the broken one never reached the backend
    assert counter(service, "hintrl_render_errors_total") == 1
    assert counter(service, "hintrl_fallbacks_total", reason="backend_error") == 1
    assert counter(service, "hintrl_backend_errors_total") == 0


async def test_past_the_deadline_the_answer_is_timeout_and_the_cache_fills_later(
    make_service: object,
) -> None:
    gate = asyncio.Event()
    backend = RecordingBackend(gate=gate)
    service: HintService = await make_service(backend, max_wait_s=0)  # type: ignore[operator]
    request = models([minigrid_request(deadline_ms=1)])
    (late,) = await service.hints(request)
    assert late.available is False
    assert late.reason is UnavailableReason.timeout
    gate.set()
    await backend.finished.wait()
    (hit,) = await service.hints(request)
    assert hit.source is HintSource.cache
    assert hit.action_name == "forward"
    assert backend.prompts == 1


async def test_malformed_answers_become_neutral_are_counted_and_not_cached(
    make_service: object,
) -> None:
    backend = RecordingBackend(answers={0: "I would go forward, probably"})
    service: HintService = await make_service(backend)  # type: ignore[operator]
    bad, good = await service.hints(models(distinct_requests(2)))
    assert bad.reason is UnavailableReason.invalid_output
    assert bad.action is None
    assert good.available
    assert counter(service, "hintrl_invalid_outputs_total") == 1
    backend.answers = {}
    (retried,) = await service.hints(models(distinct_requests(1)))
    assert retried.source is HintSource.mock


async def test_a_full_queue_refuses_at_once_and_takes_nothing(make_service: object) -> None:
    gate = asyncio.Event()
    backend = RecordingBackend(gate=gate)
    service: HintService = await make_service(backend, max_queue=4)  # type: ignore[operator]
    first = asyncio.ensure_future(service.hints(models(distinct_requests(4))))
    await backend.started.wait()
    with pytest.raises(Overloaded) as info:
        await service.hints(models(distinct_requests(6))[4:])
    assert info.value.retry_after_s >= 1
    assert counter(service, "hintrl_shed_requests_total") == 1
    gate.set()
    assert all(h.available for h in await first)
    assert backend.prompts == 4


async def test_under_overload_the_hits_are_answered_and_only_the_misses_are_overloaded(
    make_service: object,
) -> None:
    gate = asyncio.Event()
    backend = RecordingBackend(gate=gate)
    service: HintService = await make_service(backend, max_queue=4)  # type: ignore[operator]
    states = models(distinct_requests(8))
    warm, running, new = states[7], states[0], states[4:6]
    await service.cache.set_many(
        {service.key_for(warm): (b'{"a":0,"n":"left","d":null,"c":null}', 60.0)}
    )
    first = asyncio.ensure_future(service.hints(states[:4]))
    await backend.started.wait()
    mixed = asyncio.ensure_future(service.hints([warm, *new, running]))
    await asyncio.sleep(0)
    gate.set()
    hit, *shed, joined = await mixed
    assert (hit.source, hit.action_name) == (HintSource.cache, "left")
    assert [h.reason for h in shed] == [UnavailableReason.overloaded] * 2
    assert all(h.action is None and not h.available for h in shed)
    assert joined.source is HintSource.mock  # already in flight: it took no queue space
    assert all(h.available for h in await first)
    assert backend.prompts == 4  # the overloaded misses left nothing queued
    assert counter(service, "hintrl_shed_requests_total") == 1
    assert counter(service, "hintrl_fallbacks_total", reason="overloaded") == 2


class SlowCache(MemoryCache):
    """An in-process cache whose writes wait at a gate, like a Redis near its timeout."""

    def __init__(self) -> None:
        super().__init__(1000)
        self.gate = asyncio.Event()
        self.written = asyncio.Event()

    async def set_many(self, entries: Mapping[str, tuple[bytes, float]]) -> None:
        await self.gate.wait()
        await super().set_many(entries)
        self.written.set()


async def test_a_computed_hint_is_answered_before_its_cache_write_finishes(
    make_service: object,
) -> None:
    cache = SlowCache()
    backend = RecordingBackend()
    service: HintService = await make_service(backend, cache=cache)  # type: ignore[operator]
    state = models([minigrid_request(deadline_ms=2000)])
    (computed,) = await service.hints(state)
    assert computed.source is HintSource.mock, computed.reason
    assert not cache.written.is_set()
    # While the write waits, the state is a hit from memory, not a second prompt.
    (again,) = await service.hints(state)
    assert again.source is HintSource.cache
    assert backend.prompts == 1
    cache.gate.set()
    await cache.written.wait()
    (stored,) = await MemoryCache.get_many(cache, [service.key_for(state[0])])
    assert stored is not None
    (hit,) = await service.hints(state)
    assert hit.source is HintSource.cache
    assert backend.prompts == 1


async def test_an_invalid_state_is_found_when_it_misses(make_service: object) -> None:
    import msgspec

    from hintrl_schemas.domains import WireRequest

    backend = RecordingBackend()
    service: HintService = await make_service(backend)  # type: ignore[operator]
    bad = minigrid_request()
    bad["state"]["image"][1][1] = [42, 0, 0]
    wire = [
        msgspec.json.decode(msgspec.json.encode(r), type=WireRequest)
        for r in (minigrid_request(), bad)
    ]
    with pytest.raises(InvalidRequest) as info:
        await service.hints(wire)
    assert info.value.index == 1
    assert info.value.error.errors()[0]["loc"] == ("state", "image", 1, 1, 0)
    assert backend.prompts == 0


async def test_entries_live_for_the_ttl_less_its_jitter(make_service: object) -> None:
    service: HintService = await make_service(  # type: ignore[operator]
        RecordingBackend(), ttl_s=100.0, ttl_jitter=0.2
    )
    ttls = [service._ttl() for _ in range(200)]
    assert 80.0 <= min(ttls) < max(ttls) <= 100.0


async def test_while_the_model_loads_hits_are_served_and_misses_do_not_queue(
    make_service: object,
) -> None:
    loaded = asyncio.Event()
    backend = RecordingBackend(ready_gate=loaded)
    service: HintService = await make_service(backend, wait_ready=False)  # type: ignore[operator]
    warm = models(distinct_requests(1))
    await service.cache.set_many(
        {service.key_for(warm[0]): (b'{"a":0,"n":"left","d":null,"c":null}', 60.0)}
    )
    hit, miss = await service.hints([*warm, *models(distinct_requests(2))[1:]])
    assert hit.source is HintSource.cache
    assert hit.action_name == "left"
    assert miss.reason is UnavailableReason.not_ready
    assert backend.prompts == 0
    loaded.set()
    await service.backend_started()
    (served,) = await service.hints(models(distinct_requests(2))[1:])
    assert served.source is HintSource.mock


async def test_a_flooding_client_is_shed_alone_and_cannot_starve_another(
    make_service: object,
) -> None:
    gate = asyncio.Event()
    backend = RecordingBackend(gate=gate)
    service: HintService = await make_service(  # type: ignore[operator]
        backend, max_batch_size=4, max_queue=64, max_queue_per_client=40
    )
    states = models(distinct_requests(60))
    flood = asyncio.ensure_future(service.hints(states[:40], "flood"))
    await backend.started.wait()
    with pytest.raises(Overloaded, match="client 'flood' has 40 prompts queued"):
        await service.hints(states[40:41], "flood")
    victim = asyncio.ensure_future(service.hints(states[50:52], "victim"))
    await asyncio.sleep(0)
    gate.set()
    assert all(h.source is HintSource.mock for h in await victim)
    # The victim's two prompts ran in the second batch, not behind the flood's 40.
    order: list[object] = list(states)
    in_batch = [[order.index(r.request) for r in batch] for batch in backend.batches]
    assert in_batch[1] == [4, 50, 5, 51]
    assert len(await flood) == 40
    assert counter(service, "hintrl_client_shed_requests_total", client="flood") == 1
    assert counter(service, "hintrl_client_hints_total", client="victim", source="mock") == 2
    assert counter(service, "hintrl_client_hints_total", client="flood", source="mock") == 40
