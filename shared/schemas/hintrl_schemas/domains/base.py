"""What a domain supplies to the core: its name, action set, request model and encoders."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from hintrl_schemas.base import Encoding, HintRequestBase
from hintrl_schemas.wire import WireRequestBase

StateEncoder = Callable[[Any, str], str]
"""(validated state, goal) -> the state written as prompt text."""


@dataclass(frozen=True)
class DomainSpec:
    """Everything the core needs to know about one domain; the core never names a domain."""

    name: str
    actions: tuple[str, ...]
    request_model: type[HintRequestBase]
    wire_model: type[WireRequestBase]
    encoders: Mapping[Encoding, StateEncoder]

    def action_index(self, name: str) -> int | None:
        try:
            return self.actions.index(name)
        except ValueError:
            return None
