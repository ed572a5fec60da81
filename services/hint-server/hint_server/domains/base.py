"""What a domain supplies to the server: its prompt's wording, its state encoders, worked
examples, the answers it allows, their mapping to actions, the mock's rule, and the prompt
lab's picture of its state.

The prompt renderer (``hint_server.prompts``), the parser and the backends call these and
never name a domain.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import TYPE_CHECKING, ClassVar, Generic, TypeVar

from hintrl_schemas.base import HintRequestBase

if TYPE_CHECKING:
    import numpy as np

R = TypeVar("R", bound=HintRequestBase)


class ServerDomain(ABC, Generic[R]):
    """One domain on the server; ``R`` is its validated request model."""

    name: ClassVar[str]
    rule_version: ClassVar[str]
    """Bump whenever this domain's wording, encoders, candidates, mapping or mock rule
    change what is asked or answered: it is part of the cache key."""
    history_label: ClassVar[str] = "Recent actions (oldest first)"
    question_text: ClassVar[str] = "What should the agent do next?"

    @abstractmethod
    def task(self, request: R) -> str | None:
        """The task and its rules, the prompt's first section; None when the options leave
        it out. Depends on the options alone: it is part of the static prefix."""

    def legend(self, request: R) -> str | None:
        """How to read the state in the request's encoding (static, like ``task``)."""
        return None

    @abstractmethod
    def encode(self, request: R) -> str:
        """The state written in the request's encoding."""

    def goal(self, request: R) -> str:
        """What the ``Goal:`` line says."""
        return request.goal or "(none given)"

    @abstractmethod
    def answer_format(self, request: R, answers: Sequence[str]) -> str:
        """What the question asks for, e.g. "one action from this list: left, right"."""

    @abstractmethod
    def cot_steps(self, request: R) -> str:
        """What a chain of thought should go through before it answers."""

    @abstractmethod
    def candidates(self, request: R) -> Sequence[str]:
        """Every answer allowed in the request's abstraction and options: what a scoring
        backend chooses from, and a constrained decoder's choice list."""

    def normalise(self, request: R, answer: str) -> str:
        """An answer in a form comparable with ``normalise`` of each candidate."""
        return " ".join(answer.lower().split())

    def answer_confidence(self, request: R, answer: str) -> float | None:
        """The confidence an allowed answer states itself, or None when the domain's answers
        carry none (a scoring backend's probability is used instead, where there is one)."""
        return None

    @abstractmethod
    def to_action(self, request: R, answer: str) -> str | None:
        """The primitive action an allowed answer means in this state, or None when it
        cannot be played here. Deterministic: the same state and answer, the same action."""

    @abstractmethod
    def mock_rule(self, request: R) -> str:
        """The mock backend's deterministic answer, in the request's abstraction."""

    def examples(self) -> Sequence[R]:
        """Fixed example requests for few-shot prompts, answered there by ``mock_rule``."""
        return ()

    def picture(self, request: R) -> str | None:
        """The request's state drawn as an SVG document for the prompt lab (``/ui``), or None
        when the domain draws none.

        Built with ``hint_server.svg``; every drawn cell (or item) is one ``<g class="cell">``
        element whose ``data-*`` attributes say what it shows, with a ``<title>`` the browser
        shows as a tooltip.
        """
        return None

    def student_features(self, request: R) -> np.ndarray | None:
        """The state as the student hinter's input (``hint_server.student``): a float32
        vector whose size depends on the options alone, or None when this domain has no
        student (its misses then go to the model as without one). numpy is imported only
        here, when a student is asked for."""
        return None

    def student_mask(self, request: R) -> Sequence[bool] | None:
        """The actions a student may answer in this state (one flag per action of the
        domain), or None when every action may be."""
        return None

    def draws_pictures(self) -> bool:
        """Whether ``picture`` is overridden, so that the page knows without drawing one."""
        return type(self).picture is not ServerDomain.picture
