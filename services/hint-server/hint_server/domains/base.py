"""What a domain supplies to the server: prompt wording, worked examples, answers and rules."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from hintrl_schemas import Encoding


@dataclass(frozen=True)
class ServerDomain:
    name: str
    task: str
    """The task and the rules, the first section of every prompt."""
    legends: Mapping[Encoding, str]
    mock_rule: Callable[[Any], str]
    """Request -> the mock backend's deterministic answer, in the request's abstraction."""
    candidates: Callable[[Any], Sequence[str]]
    """Request -> every answer allowed in its abstraction: what a scoring backend chooses
    from, and a constrained decoder's choice list."""
    to_action: Callable[[Any, str], str | None]
    """(request, answer in its abstraction) -> the primitive action it means now, or None.
    Deterministic: the same state and answer always give the same action."""
    examples: Callable[[], Sequence[Any]] = field(default=lambda: ())
    """Fixed example requests for few-shot prompts, answered there by ``mock_rule``."""
