"""The HTTP API in-process: routes, the error envelope, readiness, metrics, security."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path
from typing import Any

import httpx
import pytest

from hint_server.settings import Settings
from hintrl_schemas import DOMAINS
from tests.helpers import RecordingBackend, distinct_requests, failing_render, minigrid_request

EXAMPLES = Path(__file__).parents[2] / "examples"


def assert_envelope(response: httpx.Response, status: int, type_: str) -> dict[str, Any]:
    assert response.status_code == status, response.text
    body = response.json()
    assert set(body) == {"error"}
    assert set(body["error"]) == {"type", "message", "param"}
    assert body["error"]["type"] == type_
    assert body["error"]["message"]
    error: dict[str, Any] = body["error"]
    return error


async def test_the_example_gets_a_mock_hint_then_a_cached_one(make_client: Any) -> None:
    body = (EXAMPLES / "minigrid_hint.json").read_bytes()
    async with make_client() as client:
        first = await client.post(
            "/v1/hint", content=body, headers={"content-type": "application/json"}
        )
        second = await client.post("/v1/hint", content=body)
    assert first.status_code == 200
    assert first.json()["source"] == "mock"
    assert first.json()["action_name"] == "forward"
    assert first.json()["action"] == 2
    assert first.json()["available"] is True
    assert second.json()["source"] == "cache"


async def test_the_tictactoe_examples_get_legal_cells(make_client: Any) -> None:
    one = (EXAMPLES / "tictactoe_hint.json").read_bytes()
    batch = (EXAMPLES / "tictactoe_hints.json").read_bytes()
    async with make_client() as client:
        hint = (await client.post("/v1/hint", content=one)).json()
        hints = (await client.post("/v1/hints", content=batch)).json()["hints"]
        prompt = (await client.post("/v1/prompt", content=one)).json()
    assert hint["source"] == "mock"
    assert (hint["action"], hint["action_name"]) == (8, "8")  # X completes 0-4-8
    legal = [r["state"]["legal"] for r in json.loads(batch)["requests"]]
    assert all(
        h["available"] and h["action"] in cells for h, cells in zip(hints, legal, strict=True)
    )
    assert [h["action_name"] for h in hints] == ["8", "8", "3"]
    assert prompt["allowed_actions"] == [str(k) for k in range(9)]
    assert prompt["allowed_answers"] == ["2", "3", "6", "7", "8"]


async def test_an_occupied_cell_is_counted_as_an_invalid_output(make_client: Any) -> None:
    request = json.loads((EXAMPLES / "tictactoe_hint.json").read_text())
    request["options"]["available_actions"] = False
    backend = RecordingBackend(answers={0: "0"})  # cell 0 holds an X
    async with make_client(backend=backend) as client:
        hint = (await client.post("/v1/hint", json=request)).json()
        metrics = (await client.get("/metrics")).text
    assert hint["available"] is False
    assert hint["reason"] == "invalid_output"
    assert "hintrl_invalid_outputs_total 1.0" in metrics


async def test_a_batch_is_answered_in_order(make_client: Any) -> None:
    requests = [
        minigrid_request(goal=g)
        for g in ("go to the red ball", "go to the blue key", "go to the red ball")
    ]
    requests[1]["state"]["image"][3][5] = [2, 5, 0]  # a wall right ahead: explore turns
    async with make_client() as client:
        response = await client.post("/v1/hints", json={"requests": requests})
    assert response.status_code == 200
    names = [h["action_name"] for h in response.json()["hints"]]
    assert names == ["forward", "right", "forward"]


async def test_prompt_shows_what_a_model_sees_without_calling_one(make_client: Any) -> None:
    backend = RecordingBackend()
    async with make_client(backend=backend) as client:
        response = await client.post(
            "/v1/prompt", json=minigrid_request(options={"prompting": "cot"})
        )
        hint = await client.post("/v1/hint", json=minigrid_request(options={"prompting": "cot"}))
    body = response.json()
    assert response.status_code == 200
    assert "Goal: go to the red ball" in body["prompt"]
    assert "Answer: " in body["prompt"]
    assert body["allowed_actions"][2] == "forward"
    assert body["model_id"] == "recording-v1"
    assert backend.prompts == 1  # only the /v1/hint call reached the backend
    assert body["cache_key"].startswith("hintrl:v1:")
    assert hint.status_code == 200


async def test_a_request_that_cannot_be_rendered_is_a_500_envelope_on_prompt(
    make_client: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    failing_render(monkeypatch, "explode")
    async with make_client() as client:
        response = await client.post("/v1/prompt", json=minigrid_request(goal="explode"))
        fine = await client.post("/v1/prompt", json=minigrid_request())
    # The request is valid: the server failed on it, and says so (not "internal error").
    assert response.status_code == 500
    error = response.json()["error"]
    assert error["type"] == "render_error"
    assert "could not render" in error["message"]
    assert fine.status_code == 200


async def test_a_request_without_a_domain_is_a_422_on_every_route(make_client: Any) -> None:
    request = minigrid_request()
    del request["domain"]
    async with make_client() as client:
        batch = await client.post("/v1/hints", json={"requests": [request]})
        one = await client.post("/v1/hint", json=request)
        prompt = await client.post("/v1/prompt", json=request)
    assert batch.status_code == 422, batch.text
    assert batch.json()["error"]["param"] == "requests[0].domain"
    for response in (one, prompt):
        assert response.status_code == 422, response.text
        assert response.json()["error"]["param"] == "domain"


async def test_readiness_is_503_until_the_backend_has_loaded(make_client: Any) -> None:
    loaded = asyncio.Event()
    backend = RecordingBackend(ready_gate=loaded)
    async with make_client(backend=backend) as client:
        loading = await client.get("/readyz")
        alive = await client.get("/healthz")
        loaded.set()
        await client.app.state.service.backend_started()
        ready = await client.get("/readyz")
    assert_envelope(loading, 503, "not_ready")
    assert alive.status_code == 200
    assert ready.status_code == 200
    body = ready.json()
    assert {k: body[k] for k in ("status", "backend", "cache")} == {
        "status": "ready",
        "backend": "ready",
        "cache": "ok",
    }
    assert body["key"]["model"] == backend.model_id  # the near cache's key parameters


async def test_metrics_count_requests_hints_and_the_cache(make_client: Any) -> None:
    async with make_client() as client:
        await client.post("/v1/hints", json={"requests": distinct_requests(3)})
        await client.post("/v1/hints", json={"requests": distinct_requests(3)})
        await client.post("/v1/hint", json={"domain": "nope"})
        text = (await client.get("/metrics")).text
    for line in (
        'hintrl_http_requests_total{route="/v1/hints",status="200"} 2.0',
        'hintrl_http_requests_total{route="/v1/hint",status="422"} 1.0',
        'hintrl_hints_total{source="mock"} 3.0',
        'hintrl_hints_total{source="cache"} 3.0',
        'hintrl_cache_lookups_total{result="hit"} 3.0',
        'hintrl_cache_lookups_total{result="miss"} 3.0',
        "hintrl_backend_batch_size_count 1.0",
        "hintrl_queue_depth 0.0",
    ):
        assert line in text


@pytest.mark.parametrize(
    ("body", "param", "words"),
    [
        (b"{not json", None, "Invalid JSON"),
        (b"\xff\xfe{}", None, "JSON"),
        (json.dumps({"requests": []}).encode(), "requests", "at least 1"),
        (
            json.dumps({"requests": [minigrid_request(domain="chess")]}).encode(),
            "requests[0].domain",
            "chess",
        ),
        (
            json.dumps(
                {"requests": [minigrid_request(), minigrid_request(history=["fly"])]}
            ).encode(),
            "requests[1].history[0]",
            "'left'",
        ),
    ],
)
async def test_bad_batches_get_422_naming_the_field(
    make_client: Any, body: bytes, param: str | None, words: str
) -> None:
    async with make_client() as client:
        response = await client.post("/v1/hints", content=body)
    error = assert_envelope(response, 422, "invalid_request")
    assert error["param"] == param
    assert words in error["message"]


async def test_a_bad_image_found_on_a_miss_names_its_cell(make_client: Any) -> None:
    bad = minigrid_request()
    bad["state"]["image"][4][2] = [3, 9, 0]
    backend = RecordingBackend()
    async with make_client(backend=backend) as client:
        response = await client.post("/v1/hints", json={"requests": [minigrid_request(), bad]})
        single = await client.post("/v1/hint", json=bad)
    error = assert_envelope(response, 422, "invalid_request")
    assert error["param"] == "requests[1].state.image[4][2][1]"
    assert assert_envelope(single, 422, "invalid_request")["param"] == "state.image[4][2][1]"
    assert backend.prompts == 0


async def test_unknown_routes_and_methods_use_the_envelope(make_client: Any) -> None:
    async with make_client() as client:
        assert_envelope(await client.get("/v2/hints"), 404, "not_found")
        assert_envelope(await client.get("/v1/hints"), 405, "method_not_allowed")


async def test_the_api_key_guards_everything_but_healthz(make_client: Any) -> None:
    settings = Settings(api_key="s3cret")
    async with make_client(settings) as client:
        assert (await client.get("/healthz")).status_code == 200
        for method, path in (
            ("POST", "/v1/hint"),
            ("GET", "/metrics"),
            ("GET", "/readyz"),
            ("GET", "/docs"),
            ("GET", "/openapi.json"),
        ):
            response = await client.request(method, path, json=minigrid_request())
            error = assert_envelope(response, 401, "unauthorized")
            assert "s3cret" not in error["message"]
            assert response.headers["www-authenticate"] == "Bearer"
        wrong = await client.post(
            "/v1/hint", json=minigrid_request(), headers={"authorization": "Bearer s3cre"}
        )
        assert_envelope(wrong, 401, "unauthorized")
        right = await client.post(
            "/v1/hint", json=minigrid_request(), headers={"authorization": "Bearer s3cret"}
        )
        assert right.status_code == 200


async def test_metrics_can_be_public_while_hints_stay_guarded(make_client: Any) -> None:
    async with make_client(Settings(api_key="k", metrics_public=True)) as client:
        assert (await client.get("/metrics")).status_code == 200
        assert (await client.post("/v1/hint", json=minigrid_request())).status_code == 401


async def test_bodies_over_the_limit_get_413(make_client: Any) -> None:
    big = json.dumps({"requests": distinct_requests(20)}).encode()
    async with make_client(Settings(max_body_bytes=4096)) as client:
        declared = await client.post("/v1/hints", content=big)

        async def chunks() -> Any:
            for i in range(0, len(big), 1000):
                yield big[i : i + 1000]

        streamed = await client.post("/v1/hints", content=chunks())
        small = await client.post("/v1/hint", json=minigrid_request())
    assert_envelope(declared, 413, "too_large")
    assert_envelope(streamed, 413, "too_large")
    assert small.status_code == 200


async def test_a_full_queue_answers_503_with_retry_after(make_client: Any) -> None:
    gate = asyncio.Event()
    backend = RecordingBackend(gate=gate)
    async with make_client(Settings(max_queue=4), backend=backend) as client:
        first = asyncio.ensure_future(
            client.post("/v1/hints", json={"requests": distinct_requests(4)})
        )
        await backend.started.wait()
        shed = await client.post("/v1/hints", json={"requests": distinct_requests(5)[4:]})
        health = await client.get("/healthz")
        gate.set()
        accepted = await first
    assert_envelope(shed, 503, "overloaded")
    assert int(shed.headers["retry-after"]) >= 1
    assert health.status_code == 200
    assert accepted.status_code == 200
    assert all(h["available"] for h in accepted.json()["hints"])


async def test_a_full_queue_still_answers_a_batch_s_hits(make_client: Any) -> None:
    gate = asyncio.Event()
    backend = RecordingBackend(gate=gate)
    warm, *misses = distinct_requests(7)[4:]
    async with make_client(Settings(max_queue=4), backend=backend) as client:
        gate.set()
        assert (await client.post("/v1/hint", json=warm)).json()["source"] == "mock"
        gate.clear()
        backend.started.clear()
        first = asyncio.ensure_future(
            client.post("/v1/hints", json={"requests": distinct_requests(4)})
        )
        await backend.started.wait()
        mixed = await client.post("/v1/hints", json={"requests": [warm, *misses]})
        gate.set()
        await first
    assert mixed.status_code == 200, mixed.text
    hit, *shed = mixed.json()["hints"]
    assert hit["source"] == "cache"
    assert [h["reason"] for h in shed] == ["overloaded", "overloaded"]


async def test_openapi_documents_the_bodies_with_examples(make_client: Any) -> None:
    async with make_client() as client:
        spec = (await client.get("/openapi.json")).json()
        docs = await client.get("/docs")
    assert docs.status_code == 200
    schemas = spec["components"]["schemas"]
    assert {"HintBatchRequest", "HintRequest", "Hint", "ErrorResponse"} <= set(schemas)
    for path, batch in (("/v1/hints", True), ("/v1/hint", False), ("/v1/prompt", False)):
        body = spec["paths"][path]["post"]["requestBody"]["content"]["application/json"]
        # One named example per registered domain, each of that domain.
        assert set(body["examples"]) == set(DOMAINS)
        for name, example in body["examples"].items():
            value = example["value"]["requests"][0] if batch else example["value"]
            assert value["domain"] == name
            assert value == json.loads(json.dumps(DOMAINS[name].example))
    assert "422" in spec["paths"]["/v1/hints"]["post"]["responses"]


async def test_client_ids_label_metrics_and_log_lines(
    make_client: Any, caplog: pytest.LogCaptureFixture
) -> None:
    backend = RecordingBackend(answers={0: "I would rather dance"})
    async with make_client(backend=backend) as client:
        a = await client.post(
            "/v1/hints",
            json={"requests": distinct_requests(3)},
            headers={"x-client-id": "trainer-a"},
        )
        backend.answers = {}
        b = await client.post("/v1/hint", json=minigrid_request(), headers={"X-Client-Id": "b"})
        anonymous = await client.post("/v1/hint", json=distinct_requests(5)[4])
        text = (await client.get("/metrics")).text
    assert a.status_code == b.status_code == anonymous.status_code == 200
    assert 'hintrl_client_hints_total{client="trainer-a",source="mock"} 2.0' in text
    assert 'hintrl_client_hints_total{client="trainer-a",source="fallback"} 1.0' in text
    assert 'hintrl_client_hints_total{client="b",source="mock"} 1.0' in text
    assert 'hintrl_client_hints_total{client="anonymous",source="mock"} 1.0' in text
    (invalid,) = [r for r in caplog.records if "not an allowed action" in r.getMessage()]
    assert getattr(invalid, "client_id", None) == "trainer-a"


@pytest.mark.parametrize(
    "client_id", [b"", b"-starts-with-a-dash", b"has space", b"x" * 65, "é".encode()]
)
async def test_a_malformed_client_id_gets_422(make_client: Any, client_id: bytes) -> None:
    async with make_client() as client:
        response = await client.post(
            "/v1/hint", json=minigrid_request(), headers={"x-client-id": client_id}
        )
    error = assert_envelope(response, 422, "invalid_request")
    assert error["param"] == "header.x-client-id"


def test_made_up_client_ids_cannot_grow_the_metrics_without_bound() -> None:
    from hint_server.metrics import OTHER_CLIENTS, ClientLabels

    labels = ClientLabels(max_clients=2)
    assert [labels(c) for c in ("a", "b", "c", "a", "d")] == ["a", "b", OTHER_CLIENTS, "a", "other"]


def test_log_lines_inside_a_request_carry_its_client_id() -> None:
    import logging

    from hint_server.logs import ClientIdFilter, client_id_var

    record = logging.LogRecord("x", logging.INFO, __file__, 1, "hello", None, None)
    ClientIdFilter().filter(record)
    assert not hasattr(record, "client_id")
    token = client_id_var.set("trainer-7")
    try:
        ClientIdFilter().filter(record)
    finally:
        client_id_var.reset(token)
    assert record.client_id == "trainer-7"  # type: ignore[attr-defined]


async def test_the_student_route_says_how_the_student_learns(make_client: Any) -> None:
    pytest.importorskip("torch")
    settings = Settings(backend="mock", student=True, student_min_confidence=0.0)
    async with make_client(settings) as client:
        first = await client.post("/v1/hints", json={"requests": distinct_requests(3)})
        assert [h["reason"] for h in first.json()["hints"]] == ["unsure"] * 3
        status: dict[str, Any] = {}
        for _ in range(400):  # the teacher's background calls
            status = (await client.get("/v1/student")).json()
            if status["students"] and status["students"][0]["labels"] == 3:
                break
            await asyncio.sleep(0.01)
        metrics = (await client.get("/metrics")).text
    assert status["enabled"] is True
    (student,) = status["students"]
    assert student["domain"] == "minigrid"
    assert student["labels"] == 3
    assert student["unsure"] == 3
    assert status["teacher"]["calls"] == 3
    assert status["model_prompts"] == 3
    assert "hintrl_student_labels_total 3.0" in metrics
    assert "hintrl_teacher_calls_total 3.0" in metrics


async def test_without_a_student_the_route_says_so(make_client: Any) -> None:
    async with make_client(Settings(backend="mock")) as client:
        status = (await client.get("/v1/student")).json()
    assert status["enabled"] is False
    assert status["students"] == []
