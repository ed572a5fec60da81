"""Turn a backend's raw answer into an allowed action, or say it is not one."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from hint_server.backends.base import BackendAnswer
from hintrl_schemas import DomainSpec

_ANSWER_LINE = re.compile(r"answer\s*:\s*(.+)$", re.IGNORECASE)
_STRIP = " \t\r\n'\"`.*()[]<>"


@dataclass(frozen=True)
class Proposal:
    action: int
    action_name: str
    distribution: dict[str, float] | None = None
    confidence: float | None = None


def _normalise(text: str) -> str:
    lines = [line for line in text.strip().splitlines() if line.strip()]
    if not lines:
        return ""
    last = lines[-1].strip()
    match = _ANSWER_LINE.search(last)
    if match:
        last = match.group(1)
    return last.strip(_STRIP).lower()


def parse_answer(spec: DomainSpec, answer: BackendAnswer) -> Proposal | None:
    """The proposal, or None when the answer is not exactly one allowed action."""
    name = _normalise(answer.text)
    index = spec.action_index(name)
    if index is None:
        return None
    distribution = None
    confidence = None
    if answer.distribution is not None:
        dist = answer.distribution
        if set(dist) - set(spec.actions):
            return None
        if not all(
            isinstance(p, float | int) and math.isfinite(p) and p >= 0 for p in dist.values()
        ):
            return None
        distribution = {a: float(p) for a, p in dist.items()}
        confidence = distribution.get(name)
    return Proposal(index, name, distribution, confidence)
