"""Prompt rendering: the sections of thesis Figure 4.2, in that order.

Task, legend and goal first (priming the model with intent before the state), then the state,
the recent actions, and the question, which always says what may be answered. The sections
that do not depend on the state (task, legend, worked examples) form the prompt's static
``prefix``: a backend may compute it once and reuse it for every prompt that shares it. What
each section says is the domain's (``hint_server.domains``); the order and the answer lead
are the same for every domain.
"""

from __future__ import annotations

import unicodedata
from dataclasses import dataclass
from typing import Any

from hint_server.domains import ServerDomain, server_domain
from hintrl_schemas import DomainSpec, Prompting
from hintrl_schemas.base import HintRequestBase

# v3: the goal is written on one line (a mission's line breaks could forge prompt sections).
TEMPLATE_VERSION = "v3"
"""Bump whenever the shared template's wording changes: it is part of the cache key, as is
each domain's ``rule_version``."""

ANSWER_LEAD = "Answer:"
"""Where the answer starts. A direct prompt ends with it; after a chain of thought a scoring
backend appends it; either way the answer is what follows it."""

_SEPARATOR = "\n\n"


@dataclass(frozen=True)
class RenderedPrompt:
    prefix: str
    """The static part, shared by every request of the domain with the same options."""
    suffix: str
    """The rest: goal, state, recent actions and the question."""
    allowed_answers: tuple[str, ...]
    """What the question allows, in the request's abstraction."""
    template_version: str

    @property
    def text(self) -> str:
        return self.prefix + self.suffix


def template_version(spec: DomainSpec) -> str:
    """The shared template's version and the domain's rule version: what the cache key
    names, so that a change to either gives new keys."""
    return f"{TEMPLATE_VERSION}+{spec.name}.{server_domain(spec.name).rule_version}"


def _history(domain: ServerDomain[Any], request: HintRequestBase) -> str:
    history = [str(a) for a in getattr(request, "history", ())]
    return f"{domain.history_label}: {', '.join(history) if history else '(none yet)'}"


def _question(domain: ServerDomain[Any], request: HintRequestBase, answers: tuple[str, ...]) -> str:
    answer = domain.answer_format(request, answers)
    if request.options.prompting is Prompting.cot:
        return (
            f"Think step by step: {domain.cot_steps(request)}. Then write the final line as "
            f"'{ANSWER_LEAD} ' and {answer}."
        )
    return f"{domain.question_text} Reply with {answer}, and nothing else.\n{ANSWER_LEAD}"


def _example(domain: ServerDomain[Any], i: int, request: HintRequestBase) -> str:
    example = domain.examples()[i].model_copy(update={"options": request.options})
    return (
        f"Example {i + 1}.\nGoal: {domain.goal(example)}\nState:\n{domain.encode(example)}\n"
        f"{ANSWER_LEAD} {domain.mock_rule(example)}"
    )


def one_line(text: str) -> str:
    """``text`` with every run of white space (line breaks included) one space, and control
    characters dropped: a goal stays inside its ``Goal:`` line whatever it says."""
    printable = "".join(
        ch for ch in text if not unicodedata.category(ch).startswith("C") or ch.isspace()
    )
    return " ".join(printable.split())


def render(spec: DomainSpec, request: HintRequestBase) -> RenderedPrompt:
    """The prompt for ``request``: a static prefix (task, legend, examples) and its suffix.

    What the caller wrote (the goal) is data inside the prompt's sections, never a section:
    the allowed answers come from the domain and the state alone.
    """
    domain = server_domain(spec.name)
    if request.goal != one_line(request.goal):
        request = request.model_copy(update={"goal": one_line(request.goal)})
    static = [s for s in (domain.task(request), domain.legend(request)) if s]
    if request.options.prompting is Prompting.few_shot:
        static += [_example(domain, i, request) for i in range(len(domain.examples()))]
    answers = tuple(domain.candidates(request))
    sections = [
        f"Goal: {domain.goal(request)}",
        f"State:\n{domain.encode(request)}",
        _history(domain, request),
        _question(domain, request, answers),
    ]
    return RenderedPrompt(
        prefix=_SEPARATOR.join(static) + _SEPARATOR if static else "",
        suffix=_SEPARATOR.join(sections),
        allowed_answers=answers,
        template_version=template_version(spec),
    )
