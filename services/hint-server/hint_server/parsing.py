"""Turn a backend's raw answer into an allowed action, or say it is not one.

The answer is the last non-empty line (after ``Answer:`` when it says so), in the request's
abstraction. It must be one of the answers the prompt allowed (compared after the domain's
normalisation); only then does the domain map it to a primitive action. Anything else is not
an action: a domain's mapping is lenient, so free text that merely mentions an object or
a verb must never reach it.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass

from hint_server.backends.base import BackendAnswer
from hint_server.domains import server_domain
from hintrl_schemas import DomainSpec
from hintrl_schemas.base import HintRequestBase

_ANSWER_LINE = re.compile(r"answer\s*:\s*(.+)$", re.IGNORECASE)
_QUOTES = " \t\r\n'\"`*"


@dataclass(frozen=True)
class Proposal:
    action: int
    action_name: str
    distribution: dict[str, float] | None = None
    confidence: float | None = None


def action_distribution(
    spec: DomainSpec, request: HintRequestBase, candidates: Mapping[str, float]
) -> dict[str, float]:
    """Each allowed answer's probability, summed per primitive action it means in this
    state (answers that mean none here are left out)."""
    to_action = server_domain(spec.name).to_action
    distribution: dict[str, float] = {}
    for candidate, p in candidates.items():
        action = to_action(request, candidate)
        if action is not None:
            distribution[action] = distribution.get(action, 0.0) + p
    return distribution


def final_answer(text: str) -> str:
    """The answer a text ends with: its last line, after ``Answer:``, unquoted."""
    lines = [line for line in text.strip().splitlines() if line.strip()]
    if not lines:
        return ""
    last = lines[-1].strip()
    match = _ANSWER_LINE.search(last)
    if match:
        last = match.group(1)
    return last.strip(_QUOTES).removesuffix(".").strip(_QUOTES)


def _valid_distribution(spec: DomainSpec, dist: dict[str, float]) -> bool:
    if set(dist) - set(spec.actions):
        return False
    return all(isinstance(p, float | int) and math.isfinite(p) and p >= 0 for p in dist.values())


def parse_answer(
    spec: DomainSpec, request: HintRequestBase, answer: BackendAnswer
) -> Proposal | None:
    """The proposal, or None when the answer does not mean exactly one allowed action."""
    domain = server_domain(spec.name)
    final = final_answer(answer.text)
    text = domain.normalise(request, final)
    allowed = {domain.normalise(request, c): c for c in domain.candidates(request)}
    candidate = allowed.get(text) if text else None
    name = domain.to_action(request, candidate) if candidate is not None else None
    index = spec.action_index(name) if name is not None else None
    if name is None or index is None:
        return None
    distribution = None
    # A generative backend's answer may state its own confidence (DoND's JSON); a scoring
    # backend's probability of the answer takes its place below.
    confidence = domain.answer_confidence(request, final)
    if answer.distribution is not None:
        if not _valid_distribution(spec, dict(answer.distribution)):
            return None
        distribution = {a: float(p) for a, p in answer.distribution.items()}
        confidence = distribution.get(name)
    return Proposal(index, name, distribution, confidence)
