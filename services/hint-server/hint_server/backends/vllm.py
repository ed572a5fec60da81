"""The vllm backend: an in-process vLLM engine on a GPU (the optional extra ``vllm``).

Direct prompts are constrained to the allowed answers (structured outputs, ``choice``), so
the answer is always one of them; chain-of-thought prompts generate freely and the parser
reads their last line. Prefix caching is on: every prompt of a domain and option set shares
its static prefix. vLLM is imported in ``start``; without it, or without a GPU, start-up
fails with a message that says so, and ``/readyz`` reports the backend failed.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from hint_server.backends.base import BackendAnswer, BackendRequest
from hint_server.backends.model_store import ModelUnavailable, converted_folder, resolve
from hint_server.backends.openai import DIRECT_MAX_TOKENS
from hint_server.settings import Settings
from hintrl_schemas import HintSource, Prompting

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Generation:
    prompt: str
    choices: Sequence[str] | None
    """Allowed answers for constrained decoding; None generates freely."""
    max_tokens: int


class Engine(Protocol):
    def generate(self, batch: Sequence[Generation]) -> list[str]: ...


class VLLMEngine:
    """``vllm.LLM`` behind the ``Engine`` protocol: greedy, one batch per call."""

    def __init__(self, model: str, *, gpu_memory_utilization: float, max_model_len: int) -> None:
        try:
            import torch
        except ImportError as exc:
            raise ModelUnavailable("the vllm backend needs: pip install 'hintrl[vllm]'") from exc
        if not torch.cuda.is_available():
            raise ModelUnavailable(
                "the vllm backend needs a CUDA GPU and none is visible; on a CPU use "
                "--backend transformers"
            )
        try:
            from vllm import LLM
        except ImportError as exc:
            raise ModelUnavailable("the vllm backend needs: pip install 'hintrl[vllm]'") from exc
        self._llm = LLM(
            model=model,
            enable_prefix_caching=True,
            gpu_memory_utilization=gpu_memory_utilization,
            max_model_len=max_model_len,
        )

    def generate(self, batch: Sequence[Generation]) -> list[str]:
        from vllm import SamplingParams
        from vllm.sampling_params import StructuredOutputsParams

        params = [
            SamplingParams(
                temperature=0.0,
                max_tokens=g.max_tokens,
                structured_outputs=(
                    StructuredOutputsParams(choice=list(g.choices)) if g.choices else None
                ),
            )
            for g in batch
        ]
        outputs = self._llm.generate([g.prompt for g in batch], params, use_tqdm=False)
        return [o.outputs[0].text for o in outputs]


class VLLMBackend:
    source = HintSource.model
    needs_prompt = True

    def __init__(
        self,
        *,
        engine_factory: Callable[[], Engine],
        model_id: str,
        cot_max_tokens: int = 64,
    ) -> None:
        self._engine_factory = engine_factory
        self._engine: Engine | None = None
        self.model_id = model_id
        self.cot_max_tokens = cot_max_tokens

    @classmethod
    def from_settings(cls, settings: Settings) -> VLLMBackend:
        source = resolve(settings.model)

        def engine() -> Engine:
            # vLLM reads a Hugging Face folder; a GGUF is converted once, as for transformers.
            folder: Path = converted_folder(source, settings.model_cache_dir)
            return VLLMEngine(
                str(folder),
                gpu_memory_utilization=settings.vllm_gpu_memory_utilization,
                max_model_len=settings.vllm_max_model_len,
            )

        return cls(
            engine_factory=engine,
            model_id=f"vllm:{source.model_id}",
            cot_max_tokens=settings.cot_max_tokens,
        )

    @property
    def decoding(self) -> Mapping[str, Any]:
        return {"method": "choice", "temperature": 0, "cot_max_tokens": self.cot_max_tokens}

    @property
    def ready(self) -> bool:
        return self._engine is not None

    async def start(self) -> None:
        self._engine = await asyncio.to_thread(self._engine_factory)

    async def close(self) -> None:
        self._engine = None

    async def propose(self, batch: Sequence[BackendRequest]) -> list[BackendAnswer]:
        if self._engine is None:
            raise RuntimeError("the vllm backend is not started")
        generations = []
        for request in batch:
            prompt = request.prompt
            if prompt is None:
                raise ValueError("the vllm backend needs the rendered prompt")
            cot = request.request.options.prompting is Prompting.cot
            generations.append(
                Generation(
                    prompt=prompt.text,
                    choices=None if cot else prompt.allowed_answers,
                    max_tokens=self.cot_max_tokens + DIRECT_MAX_TOKENS
                    if cot
                    else DIRECT_MAX_TOKENS,
                )
            )
        texts = await asyncio.to_thread(self._engine.generate, generations)
        return [BackendAnswer(text) for text in texts]

    def count_tokens(self, text: str) -> int | None:
        return None
