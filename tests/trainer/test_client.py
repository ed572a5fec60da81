"""The trainer's HTTP client: a dead or broken server costs hints, never the run."""

from __future__ import annotations

import httpx

from hintrl_schemas import Hint, UnavailableReason
from rl_trainer.client import HintClient
from tests.helpers import free_port, minigrid_request


def test_a_dead_server_gives_neutral_hints_counted_and_then_the_breaker_stops_asking() -> None:
    attempts = 0

    def refuse(request: httpx.Request) -> httpx.Response:
        nonlocal attempts
        attempts += 1
        raise httpx.ConnectError("refused", request=request)

    with HintClient(
        "http://dead", transport=httpx.MockTransport(refuse), breaker_failures=2
    ) as client:
        for _ in range(5):
            hints = client.hints([minigrid_request(), minigrid_request()])
            assert [h.available for h in hints] == [False, False]
            assert all(h.reason is UnavailableReason.unreachable for h in hints)
    assert attempts == 2  # then the breaker is open: no more connections
    assert client.stats.fallbacks["unreachable"] == 10
    assert client.stats.failures["breaker_open"] >= 3


def test_nothing_listening_on_the_port_is_survived() -> None:
    with HintClient(f"http://127.0.0.1:{free_port()}", timeout_s=0.5) as client:
        hints = client.hints([minigrid_request()])
    assert not hints[0].available
    assert sum(client.stats.failures.values()) == 1


def test_a_server_error_or_a_body_that_is_not_hints_is_a_fallback() -> None:
    bodies = iter(
        [
            httpx.Response(503, json={"error": {"type": "overloaded"}}),
            httpx.Response(200, json={"hints": [{"action": "left"}]}),
            httpx.Response(200, json={"hints": []}),
        ]
    )
    with HintClient(
        "http://h", transport=httpx.MockTransport(lambda r: next(bodies)), breaker_failures=10
    ) as client:
        for _ in range(3):
            assert not client.hints([minigrid_request()])[0].available
    assert client.stats.failures == {"http_503": 1, "bad_body": 2}


def test_hints_are_parsed_and_the_client_id_header_is_sent() -> None:
    seen: list[httpx.Request] = []

    def answer(request: httpx.Request) -> httpx.Response:
        seen.append(request)
        hint = {"action": 2, "action_name": "forward", "available": True, "source": "mock"}
        return httpx.Response(200, json={"hints": [hint]})

    with HintClient(
        "http://h", transport=httpx.MockTransport(answer), client_id="trainer-7", api_key="k"
    ) as client:
        hints = client.hints([minigrid_request()])
    assert hints[0].action == 2
    assert seen[0].headers["x-client-id"] == "trainer-7"
    assert seen[0].headers["authorization"] == "Bearer k"
    assert len(client.stats.latency_ms) == 1


def test_a_server_that_misses_every_deadline_is_rested_longer_than_a_dead_one() -> None:
    calls = 0
    late = Hint.neutral(UnavailableReason.timeout).model_dump(mode="json")

    def answer(request: httpx.Request) -> httpx.Response:
        nonlocal calls
        calls += 1
        return httpx.Response(200, json={"hints": [late, late]})

    with HintClient(
        "http://slow",
        transport=httpx.MockTransport(answer),
        timeout_s=0.6,
        breaker_failures=3,
        breaker_reset_s=1.0,
    ) as client:
        for _ in range(10):
            hints = client.hints([minigrid_request(), minigrid_request()])
            assert not any(h.available for h in hints)
    assert calls == 3  # then it is not asked again for a while
    assert client.stats.late_calls == 3
    assert client.breaker.current_state == "open"
    assert client.breaker.reset_timeout == 6.0  # ten HTTP timeouts, not the 1 s after a refusal
    assert client.stats.fallbacks["timeout"] == 6
    assert client.stats.failures["breaker_open"] == 7
