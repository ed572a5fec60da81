"""The openai backend: any OpenAI-compatible server (``vllm serve``, llama.cpp, Ollama).

One pooled ``httpx.AsyncClient``; each prompt of a batch is one request, at most
``max_in_flight`` of them in flight at once (the rest wait their turn before their timeout
starts, so that a one-slot server such as llama.cpp's default works through a batch instead
of timing out its tail). Transport errors, 429 and 5xx are retried with exponential backoff
(tenacity); after ``breaker_failures`` failed prompts in a row the circuit breaker
(pybreaker) opens and prompts fail at once for ``breaker_reset_s``, then one probe decides.
A constraint can hold the answer to the allowed ones (vLLM's structured outputs ``choice``,
or a llama.cpp GBNF grammar); whatever comes back is validated by the parser all the same.
"""

from __future__ import annotations

import asyncio
import json
import logging
from collections.abc import Mapping, Sequence
from typing import Any

import httpx
import pybreaker
from tenacity import (
    AsyncRetrying,
    retry_if_exception,
    stop_after_attempt,
    stop_after_delay,
    wait_exponential,
)

from hint_server.backends.base import BackendAnswer, BackendRequest
from hint_server.prompts import RenderedPrompt
from hint_server.settings import AnswerConstraint, OpenAIMode, Settings
from hintrl_schemas import HintSource, Prompting

log = logging.getLogger(__name__)

DIRECT_MAX_TOKENS = 16
"""Enough for any allowed answer; a direct prompt's answer is one line."""


def gbnf_choice(answers: Sequence[str]) -> str:
    r"""A GBNF grammar (llama.cpp) that admits exactly one of ``answers``, after one space.

    >>> print(gbnf_choice(["left", 'say "hi"']))
    root ::= " "? ("left" | "say \"hi\"")
    """
    quoted = " | ".join(json.dumps(a) for a in answers)
    return f'root ::= " "? ({quoted})'


class UpstreamError(RuntimeError):
    """The server answered, but not with a completion."""


def _retryable(exc: BaseException) -> bool:
    if isinstance(exc, httpx.TransportError):
        return True
    if isinstance(exc, httpx.HTTPStatusError):
        return exc.response.status_code == 429 or exc.response.status_code >= 500
    return False


class OpenAIBackend:
    source = HintSource.model
    needs_prompt = True

    def __init__(
        self,
        *,
        base_url: str,
        model: str | None = None,
        api_key: str | None = None,
        mode: OpenAIMode = OpenAIMode.completions,
        constraint: AnswerConstraint = AnswerConstraint.none,
        timeout_s: float = 10.0,
        retries: int = 2,
        max_connections: int = 32,
        max_in_flight: int | None = None,
        breaker_failures: int = 5,
        breaker_reset_s: float = 10.0,
        cot_max_tokens: int = 64,
        start_timeout_s: float = 300.0,
        transport: httpx.AsyncBaseTransport | None = None,
    ) -> None:
        self.base_url = base_url.rstrip("/")
        self.model = model
        self.mode = mode
        self.constraint = constraint
        self.retries = retries
        self.cot_max_tokens = cot_max_tokens
        self.start_timeout_s = start_timeout_s
        headers = {"authorization": f"Bearer {api_key}"} if api_key else {}
        self._client = httpx.AsyncClient(
            base_url=self.base_url,
            headers=headers,
            timeout=timeout_s,
            limits=httpx.Limits(
                max_connections=max_connections, max_keepalive_connections=max_connections
            ),
            transport=transport,
        )
        self.breaker = pybreaker.CircuitBreaker(
            fail_max=breaker_failures, reset_timeout=breaker_reset_s
        )
        self._in_flight = asyncio.Semaphore(min(max_in_flight or max_connections, max_connections))
        self._ready = False

    @classmethod
    def from_settings(cls, settings: Settings) -> OpenAIBackend:
        key = settings.openai_api_key
        return cls(
            base_url=settings.openai_base_url,
            model=settings.model,
            api_key=key.get_secret_value() if key else None,
            mode=settings.openai_mode,
            constraint=settings.openai_constraint,
            timeout_s=settings.openai_timeout_s,
            retries=settings.openai_retries,
            max_connections=settings.openai_max_connections,
            max_in_flight=settings.openai_max_in_flight,
            breaker_failures=settings.openai_breaker_failures,
            breaker_reset_s=settings.openai_breaker_reset_s,
            cot_max_tokens=settings.cot_max_tokens,
        )

    @property
    def model_id(self) -> str:
        # The served model, not the URL: replicas serving the same model share the cache.
        return f"openai:{self.model or 'default'}"

    @property
    def decoding(self) -> Mapping[str, Any]:
        return {
            "mode": self.mode.value,
            "constraint": self.constraint.value,
            "temperature": 0,
            "cot_max_tokens": self.cot_max_tokens,
        }

    @property
    def ready(self) -> bool:
        return self._ready

    async def start(self) -> None:
        """Wait for the server to list its models (it may still be loading one)."""
        async for attempt in AsyncRetrying(
            stop=stop_after_delay(self.start_timeout_s),
            wait=wait_exponential(multiplier=0.2, max=5),
            reraise=True,
        ):
            with attempt:
                response = await self._client.get("/models")
                response.raise_for_status()
        served = [m["id"] for m in response.json().get("data", [])]
        if self.model is None:
            if not served:
                raise UpstreamError(f"{self.base_url}/models lists no model")
            self.model = served[0]
        elif served and self.model not in served:
            raise UpstreamError(f"{self.base_url} serves {served}, not {self.model!r}")
        self._ready = True
        log.info("openai backend ready", extra={"base_url": self.base_url, "model": self.model})

    async def close(self) -> None:
        self._ready = False
        await self._client.aclose()

    async def propose(self, batch: Sequence[BackendRequest]) -> list[BackendAnswer]:
        results = await asyncio.gather(*(self._one(r) for r in batch), return_exceptions=True)
        if all(isinstance(r, BaseException) for r in results):
            raise UpstreamError(f"every prompt failed: {results[0]!r}")
        return [
            BackendAnswer("", error=repr(r)) if isinstance(r, BaseException) else r for r in results
        ]

    async def _one(self, request: BackendRequest) -> BackendAnswer:
        prompt = request.prompt
        if prompt is None:
            raise ValueError("the openai backend needs the rendered prompt")
        path, body = self._body(prompt, request.request.options.prompting is Prompting.cot)
        with self.breaker.calling():
            async for attempt in AsyncRetrying(
                stop=stop_after_attempt(self.retries + 1),
                wait=wait_exponential(multiplier=0.05, max=1),
                retry=retry_if_exception(_retryable),
                reraise=True,
            ):
                # The slot is held per attempt: a backoff's sleep leaves it to the others.
                with attempt:
                    async with self._in_flight:
                        if self.breaker.current_state == pybreaker.STATE_OPEN:
                            # It opened while this prompt waited for a slot: fail now, as a
                            # prompt arriving now would, not after the server's timeouts.
                            raise pybreaker.CircuitBreakerError("opened while waiting for a slot")
                        response = await self._client.post(path, json=body)
                    response.raise_for_status()
        return BackendAnswer(self._text(response.json()))

    def _body(self, prompt: RenderedPrompt, cot: bool) -> tuple[str, dict[str, Any]]:
        body: dict[str, Any] = {
            "model": self.model,
            "temperature": 0,
            "max_tokens": self.cot_max_tokens + DIRECT_MAX_TOKENS if cot else DIRECT_MAX_TOKENS,
        }
        if not cot:
            body["stop"] = ["\n"]
            answers = list(prompt.allowed_answers)
            if self.constraint is AnswerConstraint.choice:
                body["structured_outputs"] = {"choice": answers}
            elif self.constraint is AnswerConstraint.grammar:
                body["grammar"] = gbnf_choice(answers)
        if self.mode is OpenAIMode.chat:
            body["messages"] = [{"role": "user", "content": prompt.text}]
            return "/chat/completions", body
        body["prompt"] = prompt.text
        return "/completions", body

    def _text(self, payload: Any) -> str:
        try:
            choice = payload["choices"][0]
            text = choice["message"]["content"] if self.mode is OpenAIMode.chat else choice["text"]
        except (KeyError, IndexError, TypeError) as exc:
            raise UpstreamError(f"not a completion: {str(payload)[:200]}") from exc
        if not isinstance(text, str):
            raise UpstreamError(f"the completion's text is {type(text).__name__}")
        return text

    def count_tokens(self, text: str) -> int | None:
        return None
