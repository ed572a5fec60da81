"""What a domain supplies to the core: its name, action set, request models and options."""

from __future__ import annotations

import enum
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from hintrl_schemas.base import HintRequestBase, OptionsBase
from hintrl_schemas.wire import WireRequestBase


@dataclass(frozen=True)
class DomainSpec:
    """Everything the core needs to know about one domain; the core never names a domain."""

    name: str
    actions: tuple[str, ...]
    request_model: type[HintRequestBase]
    wire_model: type[WireRequestBase]
    options_model: type[OptionsBase]
    example: Mapping[str, Any]
    """A valid request body: the API docs show it, tests start from it."""
    structure: Callable[[int], dict[str, Any]] | None = None
    """An action index in the domain's structured form (``Hint.proposal``), if it has one."""

    def action_index(self, name: str) -> int | None:
        try:
            return self.actions.index(name)
        except ValueError:
            return None

    def option_choices(self) -> dict[str, tuple[Any, ...]]:
        """Every value each option allows (an enumeration, a literal or a boolean)."""
        hints = typing.get_type_hints(self.options_model)
        choices: dict[str, tuple[Any, ...]] = {}
        for name in self.options_model.model_fields:
            kind = hints[name]
            if kind is bool:
                choices[name] = (False, True)
            elif isinstance(kind, type) and issubclass(kind, enum.Enum):
                choices[name] = tuple(kind)
            elif typing.get_origin(kind) is typing.Literal:
                choices[name] = typing.get_args(kind)
            else:
                raise TypeError(f"{self.name} option {name!r} has no finite set of values")
        return choices

    @property
    def encodings(self) -> tuple[str, ...]:
        return tuple(str(e) for e in self.option_choices()["encoding"])

    @property
    def abstractions(self) -> tuple[str, ...]:
        return tuple(str(a) for a in self.option_choices()["abstraction"])
