"""The real model backends: the embedded Gemma 3 270M in-process, and llama.cpp's server.

The first run converts the embedded GGUF (about a minute); later runs load the conversion.
The llama.cpp tests need ``pip install 'hintrl[peer]'`` (a long native build) and are
skipped, saying so, without it.
"""

from __future__ import annotations

import asyncio
from collections.abc import Iterator
from typing import Any

import pytest
from pydantic import TypeAdapter

from hint_server.backends.base import BackendRequest
from hint_server.backends.model_store import converted_folder, resolve
from hint_server.backends.transformers import TransformersBackend
from hint_server.prompts import render
from hint_server.settings import AnswerConstraint, BackendName, Settings
from hintrl_schemas import DOMAINS, HintRequest
from tests.helpers import distinct_requests, minigrid_request
from tests.peers import LLAMA_CPP_MISSING, llama_cpp_installed, llama_cpp_server

pytestmark = pytest.mark.slow
single = TypeAdapter(HintRequest)
spec = DOMAINS["minigrid"]
CACHE_DIR = Settings().model_cache_dir


def backend_requests(requests: list[dict[str, Any]]) -> list[BackendRequest]:
    out = []
    for raw in requests:
        request = single.validate_python(raw)
        out.append(BackendRequest(request, spec, render(spec, request)))
    return out


@pytest.fixture(scope="module")
def gemma() -> Iterator[TransformersBackend]:
    backend = TransformersBackend(cache_dir=CACHE_DIR, cot_max_tokens=16)
    asyncio.run(backend.start())  # loaded once for the module, outside any test's loop
    yield backend
    asyncio.run(backend.close())


@pytest.mark.parametrize(
    "options",
    [
        {},
        {"encoding": "natural", "prompting": "few_shot"},
        {"abstraction": "subgoal"},
        {"abstraction": "instruction", "encoding": "relative"},
        {"prompting": "cot"},
    ],
)
async def test_gemma_answers_an_allowed_answer_with_a_distribution(
    gemma: TransformersBackend, options: dict[str, str]
) -> None:
    batch = backend_requests(distinct_requests(3, options=options))
    answers = await gemma.propose(batch)
    for request, answer in zip(batch, answers, strict=True):
        assert request.prompt is not None
        assert (
            answer.text.splitlines()[-1].removeprefix("Answer: ") in request.prompt.allowed_answers
        )
        assert answer.distribution is not None
        assert set(answer.distribution) <= set(spec.actions)
        assert sum(answer.distribution.values()) == pytest.approx(1.0, abs=1e-4)


async def test_reusing_the_prefix_gives_the_same_distribution(gemma: TransformersBackend) -> None:
    batch = backend_requests(distinct_requests(4, options={"prompting": "few_shot"}))
    gemma.prefix_reuse = True
    reused = await gemma.propose(batch)
    gemma.prefix_reuse = False
    try:
        fresh = await gemma.propose(batch)
    finally:
        gemma.prefix_reuse = True
    for a, b in zip(reused, fresh, strict=True):
        assert a.text == b.text
        assert a.distribution is not None
        assert b.distribution is not None
        for action, p in a.distribution.items():
            assert p == pytest.approx(b.distribution[action], abs=2e-3)


async def test_batching_does_not_change_an_answer(gemma: TransformersBackend) -> None:
    batch = backend_requests(distinct_requests(5))
    together = await gemma.propose(batch)
    alone = await gemma.propose(batch[3:4])
    assert together[3].text == alone[0].text
    assert together[3].distribution is not None
    assert alone[0].distribution is not None
    assert together[3].distribution["left"] == pytest.approx(
        alone[0].distribution["left"], abs=2e-3
    )


async def test_the_server_with_the_transformers_backend_answers_from_gemma(
    make_client: Any,
) -> None:
    settings = Settings(backend=BackendName.transformers)
    async with make_client(settings) as client:
        await client.app.state.service.backend_started()
        assert (await client.get("/readyz")).status_code == 200
        response = await client.post("/v1/hint", json=minigrid_request(deadline_ms=30_000))
        hint = response.json()
        assert hint["available"], hint
        assert hint["source"] == "model"
        assert hint["action_name"] in spec.actions
        assert hint["confidence"] == pytest.approx(hint["distribution"][hint["action_name"]])


# llama.cpp's server ---------------------------------------------------------------------------

needs_llama_cpp = pytest.mark.skipif(not llama_cpp_installed(), reason=LLAMA_CPP_MISSING)


@pytest.fixture(scope="module")
def llama_server() -> Iterator[str]:
    with llama_cpp_server(resolve(None).path) as url:
        yield url


@pytest.mark.peer
@needs_llama_cpp
@pytest.mark.parametrize("constraint", [AnswerConstraint.grammar, AnswerConstraint.none])
async def test_the_openai_backend_gets_hints_from_llama_cpp(
    make_client: Any, llama_server: str, constraint: AnswerConstraint
) -> None:
    settings = Settings(
        backend=BackendName.openai, openai_base_url=llama_server, openai_constraint=constraint
    )
    async with make_client(settings) as client:
        await client.app.state.service.backend_started()
        requests = distinct_requests(3, deadline_ms=60_000)
        hints = (await client.post("/v1/hints", json={"requests": requests})).json()["hints"]
        metrics = (await client.get("/metrics")).text
    invalid = sum(1 for h in hints if h["reason"] == "invalid_output")
    assert all(h["available"] or h["reason"] == "invalid_output" for h in hints), hints
    assert all(h["action_name"] in spec.actions for h in hints if h["available"])
    if constraint is AnswerConstraint.grammar:
        assert invalid == 0  # the grammar admits nothing else
    assert f"hintrl_invalid_outputs_total {float(invalid)}" in metrics


async def test_a_local_hugging_face_folder_replaces_the_embedded_model(
    gemma: TransformersBackend,
) -> None:
    folder = converted_folder(resolve(None), CACHE_DIR)  # the conversion is such a folder
    local = TransformersBackend(model=str(folder), cache_dir=CACHE_DIR)
    assert local.model_id != gemma.model_id
    assert local.model_id.startswith(folder.name)
    await local.start()
    try:
        batch = backend_requests(distinct_requests(2))
        ours, embedded = await local.propose(batch), await gemma.propose(batch)
        assert [a.text for a in ours] == [a.text for a in embedded]  # the same weights
    finally:
        await local.close()
