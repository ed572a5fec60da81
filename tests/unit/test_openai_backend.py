"""The openai backend's requests, retries and circuit breaker, over an in-memory transport."""

from __future__ import annotations

import json
from collections.abc import Callable

import httpx
import pybreaker
import pytest
from pydantic import TypeAdapter

from hint_server.backends.base import BackendRequest
from hint_server.backends.openai import OpenAIBackend, UpstreamError
from hint_server.prompts import render
from hint_server.settings import AnswerConstraint, OpenAIMode
from hintrl_schemas import DOMAINS, HintRequest
from tests.helpers import minigrid_request

single = TypeAdapter(HintRequest)
spec = DOMAINS["minigrid"]
Handler = Callable[[httpx.Request], httpx.Response]


def backend_request(**changes: object) -> BackendRequest:
    request = single.validate_python(minigrid_request(**changes))
    return BackendRequest(request, spec, render(spec, request))


def completion(text: str) -> httpx.Response:
    return httpx.Response(200, json={"choices": [{"text": text, "index": 0}]})


def backend(handler: Handler, **kwargs: object) -> OpenAIBackend:
    return OpenAIBackend(
        base_url="http://peer/v1",
        model="gemma",
        transport=httpx.MockTransport(handler),
        **kwargs,  # type: ignore[arg-type]
    )


async def test_a_completion_request_carries_the_prompt_and_the_allowed_choices() -> None:
    seen: list[dict[str, object]] = []

    def handler(request: httpx.Request) -> httpx.Response:
        seen.append(json.loads(request.content))
        assert request.url.path == "/v1/completions"
        return completion(" left")

    answers = await backend(handler, constraint=AnswerConstraint.choice).propose(
        [backend_request()]
    )
    assert answers[0].text == " left"
    body = seen[0]
    assert str(body["prompt"]).endswith("Answer:")
    assert body["temperature"] == 0
    assert body["stop"] == ["\n"]
    assert body["structured_outputs"] == {"choice": list(spec.actions)}


async def test_chat_mode_sends_one_user_message_and_cot_is_not_constrained() -> None:
    seen: list[dict[str, object]] = []

    def handler(request: httpx.Request) -> httpx.Response:
        seen.append(json.loads(request.content))
        assert request.url.path == "/v1/chat/completions"
        return httpx.Response(
            200, json={"choices": [{"message": {"role": "assistant", "content": "Answer: left"}}]}
        )

    b = backend(
        handler, mode=OpenAIMode.chat, constraint=AnswerConstraint.choice, cot_max_tokens=50
    )
    answers = await b.propose([backend_request(options={"prompting": "cot"})])
    assert answers[0].text == "Answer: left"
    body = seen[0]
    assert body["messages"][0]["role"] == "user"  # type: ignore[index]
    assert "structured_outputs" not in body
    assert "stop" not in body
    assert body["max_tokens"] == 66


async def test_server_errors_are_retried_with_backoff() -> None:
    calls = 0

    def handler(request: httpx.Request) -> httpx.Response:
        nonlocal calls
        calls += 1
        return httpx.Response(503) if calls < 3 else completion("forward")

    answers = await backend(handler, retries=2).propose([backend_request()])
    assert answers[0].text == "forward"
    assert calls == 3


async def test_a_client_error_is_not_retried_and_fails_only_its_prompt() -> None:
    calls = 0

    def handler(request: httpx.Request) -> httpx.Response:
        nonlocal calls
        calls += 1
        if "open the door" in json.loads(request.content)["prompt"]:
            return httpx.Response(400, json={"error": "bad"})
        return completion("left")

    answers = await backend(handler, retries=3).propose(
        [backend_request(), backend_request(goal="open the door")]
    )
    assert answers[0].error is None
    assert answers[1].error is not None
    assert calls == 2


async def test_a_whole_failed_batch_raises() -> None:
    b = backend(lambda r: httpx.Response(200, json={"unexpected": True}))
    with pytest.raises(UpstreamError, match="every prompt failed"):
        await b.propose([backend_request()])


async def test_the_breaker_opens_after_consecutive_failures_and_stops_calling() -> None:
    calls = 0

    def handler(request: httpx.Request) -> httpx.Response:
        nonlocal calls
        calls += 1
        raise httpx.ConnectError("refused")

    b = backend(handler, retries=0, breaker_failures=2, breaker_reset_s=60)
    for _ in range(2):
        with pytest.raises(UpstreamError):
            await b.propose([backend_request()])
    assert b.breaker.current_state == pybreaker.STATE_OPEN
    before = calls
    with pytest.raises(UpstreamError, match="CircuitBreakerError"):
        await b.propose([backend_request()])
    assert calls == before


async def test_start_takes_the_served_model_or_refuses_a_missing_one() -> None:
    def handler(request: httpx.Request) -> httpx.Response:
        return httpx.Response(200, json={"data": [{"id": "gemma-3"}]})

    b = OpenAIBackend(base_url="http://peer/v1", transport=httpx.MockTransport(handler))
    await b.start()
    assert b.ready
    assert b.model_id == "openai:gemma-3"
    wrong = backend(handler)
    with pytest.raises(UpstreamError, match="not 'gemma'"):
        await wrong.start()


async def test_max_in_flight_holds_a_batch_to_the_servers_slots() -> None:
    import asyncio

    in_flight, most = 0, 0

    async def handler(request: httpx.Request) -> httpx.Response:
        nonlocal in_flight, most
        in_flight += 1
        most = max(most, in_flight)
        await asyncio.sleep(0)  # let the batch's other prompts in, if the backend lets them
        in_flight -= 1
        return completion(" left")

    batch = [backend_request() for _ in range(4)]
    unbounded = OpenAIBackend(
        base_url="http://peer/v1", model="gemma", transport=httpx.MockTransport(handler)
    )
    assert len(await unbounded.propose(batch)) == 4
    assert most == 4
    most = 0
    one_slot = OpenAIBackend(
        base_url="http://peer/v1",
        model="gemma",
        max_in_flight=1,
        transport=httpx.MockTransport(handler),
    )
    answers = await one_slot.propose(batch)
    assert [a.text for a in answers] == [" left"] * 4
    assert most == 1


async def test_a_slot_is_left_to_the_others_during_a_retrys_backoff() -> None:
    calls: list[str] = []

    def handler(request: httpx.Request) -> httpx.Response:
        prompt = json.loads(request.content)["prompt"]
        name = "a" if "purple key" in prompt else "b"
        calls.append(name)
        if calls == ["a"]:
            return httpx.Response(503)
        return completion(" left")

    one_slot = backend(handler, retries=1, max_in_flight=1)
    batch = [
        backend_request(goal="go to the purple key"),
        backend_request(goal="go to the grey box"),
    ]
    answers = await one_slot.propose(batch)
    assert [a.text for a in answers] == [" left", " left"]
    # b is served while a sleeps before its retry, not after it.
    assert calls == ["a", "b", "a"]


async def test_prompts_waiting_for_a_slot_fail_at_once_when_the_breaker_opens() -> None:
    import asyncio

    calls = 0

    async def handler(request: httpx.Request) -> httpx.Response:
        nonlocal calls
        calls += 1
        await asyncio.sleep(0)  # the batch's other prompts pass the breaker and queue
        return httpx.Response(503)

    one_slot = OpenAIBackend(
        base_url="http://peer/v1",
        model="gemma",
        retries=0,
        max_in_flight=1,
        breaker_failures=2,
        transport=httpx.MockTransport(handler),
    )
    with pytest.raises(UpstreamError):
        await one_slot.propose([backend_request() for _ in range(6)])
    # Two failures open it; the four already queued for the slot never reach the server.
    assert calls == 2
    assert one_slot.breaker.current_state == pybreaker.STATE_OPEN


def test_from_settings_passes_the_cap_and_the_connections_bound_it() -> None:
    from hint_server.settings import Settings

    capped = OpenAIBackend.from_settings(Settings(backend="openai", openai_max_in_flight=2))
    assert capped._in_flight._value == 2
    bounded = OpenAIBackend.from_settings(
        Settings(backend="openai", openai_max_in_flight=64, openai_max_connections=8)
    )
    assert bounded._in_flight._value == 8
    with pytest.raises(ValueError, match="greater than or equal to 1"):
        Settings(backend="openai", openai_max_in_flight=0)
