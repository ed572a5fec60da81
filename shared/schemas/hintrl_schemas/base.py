"""Domain-independent parts of the wire contract: options, the request base and the hint."""

from __future__ import annotations

from enum import StrEnum
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field

SCHEMA_VERSION = 1
"""Bumped whenever a change to these models changes what a request means."""

MAX_HISTORY = 64
MAX_GOAL_CHARS = 512
MAX_DEADLINE_MS = 60_000


class Prompting(StrEnum):
    """How the model is asked (thesis section 5.2.2); the same for every domain."""

    zero_shot = "zero_shot"
    few_shot = "few_shot"
    cot = "cot"


class HintSource(StrEnum):
    cache = "cache"
    model = "model"
    mock = "mock"
    fallback = "fallback"
    student = "student"
    """Answered by the server's student network (issue 28; a local stub until main has it)."""
    # The trainer's own sources (never from the server):
    oracle = "oracle"
    random = "random"
    noisy = "noisy"


class UnavailableReason(StrEnum):
    timeout = "timeout"
    invalid_output = "invalid_output"
    backend_error = "backend_error"
    not_ready = "not_ready"
    """The backend is still loading: only cached hints can be answered."""
    unreachable = "unreachable"
    """Client side: the server did not answer (down, refused, or the breaker is open)."""
    overloaded = "overloaded"
    """The queue could not take this state's prompt; the batch's cache hits were answered."""
    unsure = "unsure"
    """The server's student was below its confidence threshold; the model is asked in the
    background (issue 28; a local stub until main has it)."""


class OptionsBase(BaseModel):
    """Prompt options; every field changes the prompt and so is part of the cache key.

    Each domain narrows ``encoding`` and ``abstraction`` to what it supports (anything else
    is a 422 naming the field), sets its own defaults and may add options of its own.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    encoding: str
    prompting: Prompting
    abstraction: str


class HintRequestBase(BaseModel):
    """Fields every domain's request has; each domain narrows `domain` and `options` and adds
    `state` and `history`."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    domain: str = Field(description="Which domain's state this is; selects the model of `state`.")

    goal: Annotated[str, Field(max_length=MAX_GOAL_CHARS)] = Field(
        default="", description="The task description, e.g. Minigrid's mission string."
    )
    options: OptionsBase
    deadline_ms: Annotated[int, Field(ge=1, le=MAX_DEADLINE_MS, strict=True)] | None = Field(
        default=None,
        description=(
            "How long the caller waits for this hint. Past it the hint is answered "
            "`available=false, reason=timeout`; the computation still fills the cache. "
            "Defaults to the server's setting."
        ),
    )


class Hint(BaseModel):
    """One proposed action, or the neutral hint (`available=false`, `action=null`)."""

    model_config = ConfigDict(frozen=True)

    action: int | None = Field(description="Index into the domain's action set, or null.")
    action_name: str | None = None
    proposal: dict[str, Any] | None = Field(
        default=None,
        description=(
            "The action in its domain's structured form, where the domain has one (dond: "
            '{"act_type": "PROPOSE", "oA": [1, 0, 2]}, oA null for the other acts); null '
            "otherwise. Hint contract 1.1: optional, so earlier clients ignore it."
        ),
    )
    distribution: dict[str, float] | None = Field(
        default=None, description="Probability per allowed action, when the backend gives one."
    )
    confidence: float | None = None
    available: bool
    source: HintSource
    reason: UnavailableReason | None = None
    latency_ms: float = 0.0

    @classmethod
    def neutral(cls, reason: UnavailableReason, latency_ms: float = 0.0) -> Hint:
        return cls(
            action=None,
            available=False,
            source=HintSource.fallback,
            reason=reason,
            latency_ms=latency_ms,
        )
