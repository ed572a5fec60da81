"""Request and response bodies of the v1 HTTP API."""

from __future__ import annotations

from typing import Annotated, Any

from msgspec import Meta, Struct
from pydantic import BaseModel, ConfigDict, Field

from hintrl_schemas.base import Hint
from hintrl_schemas.domains import DOMAINS, HintRequest, WireRequest

MAX_BATCH = 1024


def request_examples() -> dict[str, dict[str, Any]]:
    """Each registered domain's example request, by domain: what the API docs show."""
    return {name: dict(spec.example) for name, spec in DOMAINS.items()}


class HintBatchRequest(BaseModel):
    """Hints for many environments at once; answered in order."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={"examples": [{"requests": [e]} for e in request_examples().values()]},
    )

    requests: Annotated[list[HintRequest], Field(min_length=1, max_length=MAX_BATCH)]


class WireBatchRequest(Struct, frozen=True, forbid_unknown_fields=True):
    """``HintBatchRequest`` for the hot path's decoder (see ``hintrl_schemas.wire``)."""

    requests: Annotated[list[WireRequest], Meta(min_length=1, max_length=MAX_BATCH)]


class Usage(BaseModel):
    """The model work a batch caused, like OpenAI's ``usage``: the prompts this call sent to
    the model and answered in time (cache hits and prompts already in flight cost nothing).
    Tokens are 0 where the backend has no tokenizer (the mock)."""

    model: str = Field(description="The model that computed them.")
    prompts: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    total_tokens: int = 0
    model_ms: float = Field(0.0, description="Their share of the model's batch time.")


class HintBatchResponse(BaseModel):
    hints: list[Hint]
    usage: Usage | None = Field(
        default=None, description="What the call cost in model work; optional (additive)."
    )


class PromptResponse(BaseModel):
    """What a model would be asked for one request (``POST /v1/prompt``)."""

    prompt: str
    allowed_actions: list[str] = Field(description="The domain's primitive actions.")
    allowed_answers: list[str] = Field(
        description="What the model may answer in the request's abstraction, in this state."
    )
    prompt_tokens: int | None = Field(
        default=None, description="Tokens the model reads, when the backend has a tokenizer."
    )
    prefix_chars: int = Field(
        description="Length of the static prefix a backend computes once and reuses."
    )
    template_version: str
    model_id: str
    adapter: str | None = Field(
        default=None, description="The LoRA adapter merged into the model (hint-server --adapter)."
    )
    cache_key: str


class StudentInfo(BaseModel):
    """One student hinter: one per domain, prompt options and model (the cache key's)."""

    id: str
    domain: str
    labels: int = Field(description="Model answers it trained on.")
    agreement: float | None = Field(
        description="Student = teacher: the share of labels its prediction, made before it "
        "trained on them, got right."
    )
    recent_agreement: float | None = Field(description="The same over its last 500 labels.")
    answers: int = Field(description="Misses it answered (at or above the confidence).")
    unsure: int = Field(description="Misses it left neutral (below the confidence).")


class TeacherInfo(BaseModel):
    calls: int = Field(description="Model calls sent in the background to teach.")
    queued: int = Field(description="States waiting for one now.")
    dropped: int = Field(description="States dropped, oldest first, from a full queue.")
    skipped_budget: int = Field(description="Times the budget held a call back.")


class PromptCacheInfo(BaseModel):
    hits: int = Field(description="States answered by another state's call of the same prompt.")
    misses: int = Field(description="Prompts the backend computed, with sharing on.")


class StudentStatus(BaseModel):
    """``GET /v1/student``: the student hinters, their teacher, and prompt-level sharing."""

    enabled: bool
    students: list[StudentInfo]
    teacher: TeacherInfo
    prompt_cache: PromptCacheInfo
    model_prompts: int = Field(description="Prompts the backend computed since the start.")


class ErrorDetail(BaseModel):
    type: str = Field(description="invalid_request, unauthorized, too_large, overloaded, ...")
    message: str
    param: str | None = Field(
        default=None, description="The offending field, e.g. requests[0].state"
    )


class ErrorResponse(BaseModel):
    """The one envelope every error is answered with."""

    error: ErrorDetail
