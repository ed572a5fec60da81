"""The real ``hint-server`` command: its CLI, the example request, and graceful shutdown."""

from __future__ import annotations

import asyncio
import signal
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from tests.helpers import distinct_requests
from tests.processes import ServerProcess

ROOT = Path(__file__).parents[2]


@pytest.fixture
def server() -> Iterator[ServerProcess]:
    process = ServerProcess()
    yield process
    process.stop()


def test_the_readmes_curl_example_gets_a_mock_hint(server: ServerProcess) -> None:
    body = (ROOT / "examples" / "minigrid_hint.json").read_bytes()
    response = httpx.post(
        f"{server.url}/v1/hint", content=body, headers={"content-type": "application/json"}
    )
    assert response.status_code == 200
    assert response.json()["source"] == "mock"
    assert response.json()["action_name"] == "forward"


def test_settings_come_from_flags_and_hint_variables() -> None:
    process = ServerProcess("--max-batch-size", "3", env={"HINT_API_KEY": "k"})
    try:
        assert httpx.get(f"{process.url}/metrics").status_code == 401
        metrics = httpx.get(f"{process.url}/metrics", headers={"authorization": "Bearer k"})
        assert metrics.status_code == 200
        response = httpx.post(
            f"{process.url}/v1/hints",
            json={"requests": distinct_requests(7)},
            headers={"authorization": "Bearer k"},
        )
        assert response.status_code == 200
        after = httpx.get(f"{process.url}/metrics", headers={"authorization": "Bearer k"}).text
        assert "hintrl_backend_batch_size_count 3.0" in after  # 7 prompts in batches of 3
    finally:
        logs = process.stop()
    assert '"level": "INFO"' in logs  # structured JSON logs
    assert "Bearer k" not in logs


def test_sigterm_during_a_burst_answers_every_accepted_request() -> None:
    process = ServerProcess(
        "--mock-latency-ms", "300", "--max-batch-size", "8", "--drain-timeout-s", "5"
    )

    async def burst() -> list[httpx.Response]:
        async with httpx.AsyncClient(base_url=process.url, timeout=10) as client:
            sent = [
                asyncio.ensure_future(client.post("/v1/hint", json={**r, "deadline_ms": 5000}))
                for r in distinct_requests(24)
            ]
            while True:  # wait until the server holds all of them
                metrics = (await client.get("/metrics")).text
                if "hintrl_queue_depth 24.0" in metrics:
                    break
                await asyncio.sleep(0.01)
            process.process.send_signal(signal.SIGTERM)
            return await asyncio.gather(*sent)

    started = time.monotonic()
    try:
        responses = asyncio.run(burst())
        code = process.process.wait(timeout=10)
    finally:
        logs = process.stop()
    elapsed = time.monotonic() - started
    print(f"SIGTERM with 24 accepted: all answered, exit after {elapsed:.2f} s (drain 5 s)")
    assert elapsed < 8
    assert [r.status_code for r in responses] == [200] * 24
    assert all(r.json()["available"] for r in responses)
    # uvicorn re-raises the signal once it has shut down, as a process killed by it would.
    assert code in (0, -signal.SIGTERM)
    assert "Application shutdown complete" in logs


def test_several_workers_serve_and_share_a_redis_cache(redis_url: str) -> None:
    import uuid

    # A goal of its own keeps this test's keys apart from other runs' in the shared Redis.
    request = {**distinct_requests(1)[0], "goal": f"go to the red ball {uuid.uuid4().hex}"}
    process = ServerProcess("--workers", "2", "--cache-url", redis_url, "--access-log")
    try:
        sources = [
            httpx.post(f"{process.url}/v1/hint", json=request).json()["source"] for _ in range(6)
        ]
    finally:
        logs = process.stop()
    assert sources[0] == "mock"
    assert set(sources[1:]) == {"cache"}
    assert logs.count("backend ready") == 2
    assert '"logger": "uvicorn.access"' in logs
