"""The generic text domain on the server: a prompt of the observation and the request's own
admissible commands, an answer read back as one of them, and the mock's word-overlap rule.

The candidates are the request's ``state.admissible``, so the parser, the scoring backend
and the prompt lab all work from the request's list; an answer that is none of them is not
an action (the neutral hint, ``invalid_output``).
"""

from __future__ import annotations

import textwrap
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from functools import cache
from typing import ClassVar

from hint_server import svg
from hint_server.domains.base import ServerDomain
from hintrl_schemas.domains.text import NAME, TextHintRequest, TextState, overlap_rule, slot

_WIDTH, _LINE, _WRAP, _MAX_LINES = 560, 18, 80, 12


class TextDomain(ServerDomain[TextHintRequest]):
    name: ClassVar[str] = NAME
    rule_version: ClassVar[str] = "1"
    history_label: ClassVar[str] = "Earlier commands (oldest first)"
    question_text: ClassVar[str] = "Which command should the agent type next?"

    def task(self, request: TextHintRequest) -> str:
        return (
            "An agent plays a text game: it reads what it sees and types one command a turn. "
            "Only the commands listed as admissible can be typed in the current state; they "
            "change from turn to turn. Choose the command that brings the agent closest to "
            "its goal."
        )

    def encode(self, request: TextHintRequest) -> str:
        state = request.state
        lines = [state.observation.strip() or "(no description)"]
        if state.inventory:
            lines.append(f"Inventory: {state.inventory.strip()}")
        lines.append("Admissible commands:")
        lines += [f"- {command}" for command in state.admissible]
        return "\n".join(lines)

    def answer_format(self, request: TextHintRequest, answers: Sequence[str]) -> str:
        return "exactly one of the admissible commands, written as listed"

    def cot_steps(self, request: TextHintRequest) -> str:
        return (
            "say what the goal still needs, which listed command makes progress on it, and "
            "why the others do not"
        )

    def candidates(self, request: TextHintRequest) -> list[str]:
        return list(request.state.admissible)

    def to_action(self, request: TextHintRequest, answer: str) -> str | None:
        wanted = self.normalise(request, answer)
        for index, command in enumerate(request.state.admissible):
            if self.normalise(request, command) == wanted:
                return slot(index)
        return None

    def mock_rule(self, request: TextHintRequest) -> str:
        return overlap_rule(request.goal, request.state.admissible)

    def examples(self) -> Sequence[TextHintRequest]:
        return _examples()

    def picture(self, request: TextHintRequest) -> str:
        return draw(request.state)


def _line(parent: ET.Element, y: float, text: str, **attrs: str) -> None:
    node = ET.SubElement(
        parent,
        "text",
        {"x": "8", "y": f"{y:g}", "font-family": "monospace", "font-size": "13"}
        | {"fill": "currentColor"}
        | attrs,
    )
    node.text = text


def draw(state: TextState) -> str:
    """The observation (wrapped, its first lines) above the candidates, one row each: its
    slot (the hint's ``action_name``) and the command. Each row is a ``cell``."""
    text = [w for line in state.observation.splitlines() for w in textwrap.wrap(line, _WRAP)]
    text = text[:_MAX_LINES] + (["…"] if len(text) > _MAX_LINES else [])
    if state.inventory:
        text.append(f"Inventory: {state.inventory}"[: _WRAP + 1])
    top = _LINE * (len(text) + 1)
    height = top + _LINE * (len(state.admissible) + 1) + svg.CAPTION
    root = svg.document(_WIDTH, height, "A text state and its admissible commands")
    seen = ET.SubElement(root, "g", {"class": "observation"})
    for i, line in enumerate(text):
        _line(seen, _LINE * (i + 1), line)
    grid = ET.SubElement(root, "g", {"class": "grid"})
    for i, command in enumerate(state.admissible):
        y0 = top + _LINE * i
        cell = ET.SubElement(
            grid, "g", {"class": "cell", "data-slot": slot(i), "data-command": command}
        )
        background = {"x": "0", "y": f"{y0 + 4:g}", "width": f"{_WIDTH}", "height": f"{_LINE}"}
        fill = "#f6f7f9" if i % 2 == 0 else "#ffffff"
        ET.SubElement(cell, "rect", background | {"fill": fill, "class": "ground"})
        _line(cell, y0 + _LINE, f"{slot(i):>4}  {command}")
        ET.SubElement(cell, "title").text = f"{slot(i)}: {command}"
    svg.caption(root, _WIDTH / 2, height - 6, f"{len(state.admissible)} admissible commands")
    return svg.to_text(root)


@cache
def _examples() -> tuple[TextHintRequest, ...]:
    """Two worked states for few-shot prompts (answered there by the mock's rule)."""
    bodies = [
        {
            "domain": NAME,
            "goal": "Open the red door.",
            "state": {
                "observation": "You are in a hallway. A red door is to the east, a blue door "
                "to the west.",
                "admissible": ["go west", "open red door", "open blue door", "look"],
            },
        },
        {
            "domain": NAME,
            "goal": "Put the apple on the counter.",
            "state": {
                "observation": "You are in a pantry. You hold an apple. A counter is here.",
                "admissible": ["eat apple", "put apple on counter", "drop apple", "go south"],
                "inventory": "You are carrying: an apple.",
            },
            "history": ["take apple"],
        },
    ]
    return tuple(TextHintRequest.model_validate(body) for body in bodies)


DOMAIN = TextDomain()
