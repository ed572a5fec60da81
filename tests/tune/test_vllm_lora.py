"""A tuned adapter behind vLLM: ``vllm serve BASE --enable-lora --lora-modules hinter=DIR``
lists the adapter as a model of its own, and the openai backend selects it by name.

The peer is faked with what vLLM's OpenAI server answers (``/v1/models`` lists the base and
each LoRA module, whose ``parent`` is the base); the real one needs a GPU.
"""

from __future__ import annotations

import json

import httpx
from pydantic import TypeAdapter

from hint_server.backends.base import BackendRequest
from hint_server.backends.openai import OpenAIBackend
from hint_server.prompts import render
from hint_server.settings import AnswerConstraint
from hintrl_schemas import DOMAINS, HintRequest
from tests.helpers import minigrid_request

spec = DOMAINS["minigrid"]


async def test_the_openai_backend_asks_vllm_for_the_lora_module_by_name() -> None:
    bodies: list[dict[str, object]] = []

    def vllm(request: httpx.Request) -> httpx.Response:
        if request.url.path == "/v1/models":
            models = [
                {"id": "google/gemma-3-270m", "root": "google/gemma-3-270m", "parent": None},
                {"id": "hinter", "root": "/adapters/hinter", "parent": "google/gemma-3-270m"},
            ]
            return httpx.Response(200, json={"object": "list", "data": models})
        bodies.append(json.loads(request.content))
        return httpx.Response(200, json={"choices": [{"text": " forward", "index": 0}]})

    backend = OpenAIBackend(
        base_url="http://vllm/v1",
        model="hinter",
        constraint=AnswerConstraint.choice,
        transport=httpx.MockTransport(vllm),
    )
    await backend.start()
    assert backend.model_id == "openai:hinter"  # the adapter's name is in every cache key
    request = TypeAdapter(HintRequest).validate_python(minigrid_request())
    (answer,) = await backend.propose([BackendRequest(request, spec, render(spec, request))])
    assert answer.text == " forward"
    assert bodies[0]["model"] == "hinter"
