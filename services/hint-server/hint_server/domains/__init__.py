"""Server-side parts of each domain: prompt wording, worked examples and the mock's rule.

One module per domain, registered here; the service and the prompt renderer look domains up
by name and never name one.
"""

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


def _registry() -> dict[str, ServerDomain]:
    from hint_server.domains import minigrid

    return {d.name: d for d in (minigrid.DOMAIN,)}


_DOMAINS: dict[str, ServerDomain] | None = None


def server_domain(name: str) -> ServerDomain:
    global _DOMAINS
    if _DOMAINS is None:
        _DOMAINS = _registry()
    return _DOMAINS[name]
