"""The vllm backend over a fake engine; the real engine needs a GPU (benchmarks/gpu_check.sh)."""

from __future__ import annotations

from collections.abc import Sequence

import pytest
from pydantic import TypeAdapter

from hint_server.backends.base import BackendRequest
from hint_server.backends.model_store import ModelUnavailable
from hint_server.backends.vllm import Generation, VLLMBackend, VLLMEngine
from hint_server.parsing import parse_answer
from hint_server.prompts import render
from hintrl_schemas import DOMAINS, HintRequest
from tests.helpers import minigrid_request

single = TypeAdapter(HintRequest)
spec = DOMAINS["minigrid"]


class FakeEngine:
    """Answers the first allowed choice, or a reasoning for free generations."""

    def __init__(self) -> None:
        self.batches: list[Sequence[Generation]] = []

    def generate(self, batch: Sequence[Generation]) -> list[str]:
        self.batches.append(batch)
        return [g.choices[-1] if g.choices else "It is ahead.\nAnswer: forward" for g in batch]


def backend_request(**changes: object) -> BackendRequest:
    request = single.validate_python(minigrid_request(**changes))
    return BackendRequest(request, spec, render(spec, request))


async def test_direct_prompts_are_constrained_to_the_allowed_answers() -> None:
    engine = FakeEngine()
    backend = VLLMBackend(engine_factory=lambda: engine, model_id="vllm:fake")
    assert not backend.ready
    await backend.start()
    assert backend.ready
    requests = [
        backend_request(),
        backend_request(options={"abstraction": "subgoal"}),
        backend_request(options={"prompting": "cot", "abstraction": "primitive"}),
    ]
    answers = await backend.propose(requests)
    primitive, subgoal, cot = engine.batches[0]
    assert primitive.choices == spec.actions
    assert subgoal.choices is not None
    assert "GoTo(red ball)" in subgoal.choices
    assert cot.choices is None
    assert cot.max_tokens > primitive.max_tokens
    parsed = [parse_answer(spec, r.request, a) for r, a in zip(requests, answers, strict=True)]
    assert [p.action_name if p else None for p in parsed] == ["done", "forward", "forward"]


def test_without_a_gpu_the_engine_says_so() -> None:
    torch = pytest.importorskip("torch")
    if torch.cuda.is_available():
        pytest.skip("this machine has a GPU")
    with pytest.raises(ModelUnavailable, match="needs a CUDA GPU"):
        VLLMEngine("unused", gpu_memory_utilization=0.5, max_model_len=1024)
