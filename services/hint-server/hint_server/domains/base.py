"""What a domain supplies to the server: prompt wording, worked examples, the mock's rule."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from hintrl_schemas import Encoding


@dataclass(frozen=True)
class WorkedExample:
    request: Any
    answer: str


@dataclass(frozen=True)
class ServerDomain:
    name: str
    task: str
    """The task and the rules, the first section of every prompt."""
    legends: Mapping[Encoding, str]
    mock_rule: Callable[[Any], str]
    """Request -> an action name: the mock backend's deterministic answer."""
    examples: Callable[[], Sequence[WorkedExample]] = field(default=lambda: ())
    """Fixed worked examples for few-shot prompts."""
