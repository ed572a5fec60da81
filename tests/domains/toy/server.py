"""The walk on the hint server: its prompt's wording, its answers and the mock's rule."""

from __future__ import annotations

from collections.abc import Sequence
from typing import ClassVar

from hint_server.domains.base import ServerDomain
from tests.domains.toy.schemas import ACTIONS, NAME, WalkHintRequest


class WalkDomain(ServerDomain[WalkHintRequest]):
    name: ClassVar[str] = NAME
    rule_version: ClassVar[str] = "1"

    def task(self, request: WalkHintRequest) -> str:
        return "An agent walks on a line of cells, one cell a step, to its goal cell."

    def encode(self, request: WalkHintRequest) -> str:
        return f"position {request.state.position}, goal {request.state.goal}"

    def answer_format(self, request: WalkHintRequest, answers: Sequence[str]) -> str:
        return "one action from this list: " + ", ".join(answers)

    def cot_steps(self, request: WalkHintRequest) -> str:
        return "Compare the position with the goal, then answer."

    def candidates(self, request: WalkHintRequest) -> list[str]:
        return list(ACTIONS)

    def to_action(self, request: WalkHintRequest, answer: str) -> str | None:
        return answer if answer in ACTIONS else None

    def mock_rule(self, request: WalkHintRequest) -> str:
        return "left" if request.state.goal < request.state.position else "right"


DOMAIN = WalkDomain()
