"""Prompt rendering: the sections of thesis Figure 4.2, in that order.

Task, legend and goal first (priming the model with intent before the state), then the state,
the recent actions, and the question, which always lists the allowed answers. The sections
that do not depend on the state (task, legend, worked examples) form the prompt's static
``prefix``: a backend may compute it once and reuse it for every prompt that shares it.
"""

from __future__ import annotations

import unicodedata
from dataclasses import dataclass

from hint_server.domains import ServerDomain, server_domain
from hintrl_schemas import Abstraction, DomainSpec, Prompting
from hintrl_schemas.base import HintRequestBase

# v3: the goal is written on one line (a mission's line breaks could forge prompt sections).
TEMPLATE_VERSION = "v3"
"""Bump whenever a template's wording changes: it is part of the cache key."""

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


def _state(spec: DomainSpec, request: HintRequestBase) -> str:
    encode = spec.encoders[request.options.encoding]
    return encode(getattr(request, "state"), request.goal)  # noqa: B009 - every domain has one


def _history(request: HintRequestBase) -> str:
    history = [str(a) for a in getattr(request, "history", ())]
    return ", ".join(history) if history else "(none yet)"


def _answer_format(request: HintRequestBase, answers: tuple[str, ...]) -> str:
    listed = ", ".join(answers)
    abstraction = request.options.abstraction
    if abstraction is Abstraction.subgoal:
        return f"one subgoal from this list: {listed}"
    if abstraction is Abstraction.instruction:
        return f"one instruction from this list: {listed}"
    return f"one action from this list: {listed}"


def _question(request: HintRequestBase, answers: tuple[str, ...]) -> str:
    answer = _answer_format(request, answers)
    if request.options.prompting is Prompting.cot:
        return (
            "Think step by step: where is the target relative to the agent, what is in the "
            f"way, what should happen next. Then write the final line as '{ANSWER_LEAD} ' and "
            f"{answer}."
        )
    return f"What should the agent do next? Reply with {answer}, and nothing else.\n{ANSWER_LEAD}"


def _example(domain: ServerDomain, spec: DomainSpec, i: int, request: HintRequestBase) -> str:
    example = domain.examples()[i].model_copy(update={"options": request.options})
    return (
        f"Example {i + 1}.\nGoal: {example.goal}\nState:\n{_state(spec, example)}\n"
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
    encoding = request.options.encoding
    static = [domain.task]
    if encoding in domain.legends:
        static.append(domain.legends[encoding])
    if request.options.prompting is Prompting.few_shot:
        static += [_example(domain, spec, i, request) for i in range(len(domain.examples()))]
    answers = tuple(domain.candidates(request))
    sections = [
        f"Goal: {request.goal or '(none given)'}",
        f"State:\n{_state(spec, request)}",
        f"Recent actions (oldest first): {_history(request)}",
        _question(request, answers),
    ]
    return RenderedPrompt(
        prefix=_SEPARATOR.join(static) + _SEPARATOR,
        suffix=_SEPARATOR.join(sections),
        allowed_answers=answers,
        template_version=TEMPLATE_VERSION,
    )
