"""The server over HTTP with a real Redis: hits, TTLs, and Redis going away and coming back."""

from __future__ import annotations

import asyncio
import time
import uuid
from typing import Any

import redis

from hint_server.settings import Settings
from tests.helpers import RecordingBackend, distinct_requests, minigrid_request
from tests.processes import RedisProcess


def unique_backend(**kwargs: Any) -> RecordingBackend:
    # A model id of its own keeps this test's keys apart from every other run's.
    return RecordingBackend(model_id=f"test-{uuid.uuid4().hex}", **kwargs)


async def test_misses_then_hits_through_redis(make_client: Any, redis_url: str) -> None:
    backend = unique_backend()
    async with make_client(Settings(cache_url=redis_url), backend=backend) as client:
        body = {"requests": distinct_requests(8)}
        first = (await client.post("/v1/hints", json=body)).json()["hints"]
        second = (await client.post("/v1/hints", json=body)).json()["hints"]
        key = (await client.post("/v1/prompt", json=body["requests"][0])).json()["cache_key"]
    assert {h["source"] for h in first} == {"mock"}
    assert {h["source"] for h in second} == {"cache"}
    assert [h["action"] for h in first] == [h["action"] for h in second]
    assert backend.prompts == 8
    assert redis.Redis.from_url(redis_url).exists(key)


async def test_a_second_server_shares_the_cache(make_client: Any, redis_url: str) -> None:
    model_id = f"test-{uuid.uuid4().hex}"
    body = {"requests": distinct_requests(4)}
    settings = Settings(cache_url=redis_url)
    async with make_client(settings, backend=RecordingBackend(model_id=model_id)) as one:
        await one.post("/v1/hints", json=body)
    other = RecordingBackend(model_id=model_id)
    async with make_client(settings, backend=other) as two:
        hints = (await two.post("/v1/hints", json=body)).json()["hints"]
    assert {h["source"] for h in hints} == {"cache"}
    assert other.prompts == 0


async def test_entries_carry_the_ttl_less_its_jitter(make_client: Any, redis_url: str) -> None:
    settings = Settings(cache_url=redis_url, cache_ttl_s=100, cache_ttl_jitter=0.2)
    async with make_client(settings, backend=unique_backend()) as client:
        requests = distinct_requests(20)
        await client.post("/v1/hints", json={"requests": requests})
        keys = [(await client.post("/v1/prompt", json=r)).json()["cache_key"] for r in requests]
    ttls = [redis.Redis.from_url(redis_url).pttl(k) for k in keys]
    assert all(80_000 - 1000 <= t <= 100_000 for t in ttls)
    assert len(set(ttls)) > 1


async def test_fallbacks_are_never_written_to_redis(make_client: Any, redis_url: str) -> None:
    backend = unique_backend(fail=True)
    async with make_client(Settings(cache_url=redis_url), backend=backend) as client:
        hint = (await client.post("/v1/hint", json=minigrid_request())).json()
        key = (await client.post("/v1/prompt", json=minigrid_request())).json()["cache_key"]
    assert hint["reason"] == "backend_error"
    assert not redis.Redis.from_url(redis_url).exists(key)


async def test_redis_stopped_and_restarted_mid_run(
    make_client: Any, redis_process: RedisProcess
) -> None:
    settings = Settings(cache_url=redis_process.url, cache_retry_s=0.05, cache_timeout_s=0.2)
    backend = unique_backend()
    body = {"requests": distinct_requests(4)}
    async with make_client(settings, backend=backend) as client:
        assert (await client.post("/v1/hints", json=body)).status_code == 200
        assert (await client.get("/readyz")).json()["cache"] == "ok"

        redis_process.stop()
        during = [await client.post("/v1/hints", json=body) for _ in range(5)]
        degraded = (await client.get("/readyz")).json()
        registry = client.app.state.metrics.registry
        errors = registry.get_sample_value("hintrl_cache_errors_total")
        bypassed = registry.get_sample_value("hintrl_cache_bypassed_total")

        redis_process.start()
        deadline = time.monotonic() + 10
        while (await client.get("/readyz")).json()["cache"] != "ok":
            assert time.monotonic() < deadline, "the server did not reconnect to Redis"
            await asyncio.sleep(0.05)
        await client.post("/v1/hints", json=body)  # refills the restarted, empty Redis
        after = (await client.post("/v1/hints", json=body)).json()["hints"]

    assert all(r.status_code == 200 for r in during)
    assert all(h["available"] for r in during for h in r.json()["hints"])
    # /readyz also names the cache key's parameters (key); the state is these three.
    state = {k: degraded[k] for k in ("status", "backend", "cache")}
    assert state == {"status": "degraded", "backend": "ready", "cache": "degraded"}
    assert errors >= 1
    assert bypassed >= 4
    assert {h["source"] for h in after} == {"cache"}


async def test_redis_down_at_start_still_answers(make_client: Any) -> None:
    from tests.helpers import free_port

    settings = Settings(cache_url=f"redis://127.0.0.1:{free_port()}/0", cache_timeout_s=0.2)
    async with make_client(settings, backend=unique_backend()) as client:
        responses = [await client.post("/v1/hint", json=minigrid_request()) for _ in range(3)]
        ready = await client.get("/readyz")
    assert [r.json()["source"] for r in responses] == ["mock"] * 3  # nothing cached, all served
    assert ready.status_code == 200
    assert ready.json()["status"] == "degraded"
