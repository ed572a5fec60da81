"""Prompt rendering: the sections of thesis Figure 4.2, in that order.

Task, legend and goal first (priming the model with intent before the state), then the state,
the recent actions, and the question, which always lists the allowed answers.
"""

from __future__ import annotations

from dataclasses import dataclass

from hint_server.domains import server_domain
from hintrl_schemas import Abstraction, DomainSpec, Prompting
from hintrl_schemas.base import HintRequestBase

TEMPLATE_VERSION = "v1"
"""Bump whenever a template's wording changes: it is part of the cache key."""

_ANSWER_FORMAT = {
    Abstraction.primitive: "one action from this list: {actions}",
    Abstraction.subgoal: (
        "one subgoal such as GoTo(red key), Pickup(red key), Open(blue door) or Drop(); "
        "the primitive actions are: {actions}"
    ),
    Abstraction.instruction: (
        "one short instruction such as 'go to the red key'; the primitive actions are: {actions}"
    ),
}


@dataclass(frozen=True)
class RenderedPrompt:
    text: str
    allowed_actions: tuple[str, ...]
    template_version: str


def _state(spec: DomainSpec, request: HintRequestBase) -> str:
    encode = spec.encoders[request.options.encoding]
    return encode(getattr(request, "state"), request.goal)  # noqa: B009 - every domain has one


def _history(request: HintRequestBase) -> str:
    history = [str(a) for a in getattr(request, "history", ())]
    return ", ".join(history) if history else "(none yet)"


def _question(spec: DomainSpec, request: HintRequestBase) -> str:
    answer = _ANSWER_FORMAT[request.options.abstraction].format(actions=", ".join(spec.actions))
    if request.options.prompting is Prompting.cot:
        return (
            "Think step by step: where is the target relative to the agent, what is in the "
            f"way, what should happen next. Then write the final line as 'Answer: ' and {answer}."
        )
    return f"What should the agent do next? Reply with {answer}, and nothing else."


def render(spec: DomainSpec, request: HintRequestBase) -> RenderedPrompt:
    domain = server_domain(spec.name)
    encoding = request.options.encoding
    sections = [domain.task]
    if encoding in domain.legends:
        sections.append(domain.legends[encoding])
    if request.options.prompting is Prompting.few_shot:
        for i, example in enumerate(domain.examples(), start=1):
            sections.append(
                f"Example {i}.\nGoal: {example.request.goal}\nState:\n"
                f"{_state(spec, example.request.model_copy(update={'options': request.options}))}"
                f"\nAnswer: {example.answer}"
            )
    sections += [
        f"Goal: {request.goal or '(none given)'}",
        f"State:\n{_state(spec, request)}",
        f"Recent actions (oldest first): {_history(request)}",
        _question(spec, request),
    ]
    return RenderedPrompt("\n\n".join(sections), spec.actions, TEMPLATE_VERSION)
