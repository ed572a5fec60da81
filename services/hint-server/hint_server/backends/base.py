"""The backend contract: an async, batched proposer of raw answers."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from hint_server.prompts import RenderedPrompt
from hintrl_schemas import DomainSpec, HintSource
from hintrl_schemas.base import HintRequestBase


@dataclass(frozen=True)
class BackendRequest:
    request: HintRequestBase
    domain: DomainSpec
    prompt: RenderedPrompt | None
    """The rendered prompt; None for backends that do not read one (``needs_prompt``)."""


@dataclass(frozen=True)
class BackendAnswer:
    """What a backend said, unvalidated: the parser decides whether it is an action."""

    text: str
    distribution: Mapping[str, float] | None = field(default=None)
    error: str | None = None
    """Set when this prompt alone failed (the others of the batch did not)."""
    candidates: Mapping[str, float] | None = field(default=None)
    """A scoring backend's probability of each allowed answer. ``distribution`` sums them
    per primitive action, which depends on the state; with these, an answer shared by
    another state of the same prompt gets that state's own distribution."""


class Backend(Protocol):
    source: HintSource
    needs_prompt: bool

    @property
    def model_id(self) -> str:
        """Identifies the model and its weights; part of the cache key."""

    @property
    def decoding(self) -> Mapping[str, Any]:
        """Decoding parameters that change answers; part of the cache key."""

    @property
    def ready(self) -> bool: ...

    async def start(self) -> None:
        """Load the model; the server is not ready until this returns."""

    async def propose(self, batch: Sequence[BackendRequest]) -> list[BackendAnswer]:
        """One answer per request, in order; raise when the whole call failed."""

    async def close(self) -> None: ...

    def count_tokens(self, text: str) -> int | None:
        """How many tokens the model reads for ``text``; None when it cannot tell."""
