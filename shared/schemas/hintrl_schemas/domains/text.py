"""The generic text domain: any environment that describes its state in words and names the
commands it admits (TextWorld, a BabyAI-Text describer, a user's own env).

Unlike the hand-written domains, the actions are not fixed: each request carries its own
``admissible`` commands, since they change from state to state. The domain's action set is
``MAX_COMMANDS`` slots, ``c0``, ``c1``, …: a hint's ``action`` is the index of the hinted
command in the request's ``admissible`` list (``c3`` is its fourth command), which is also
the trainer's ``Discrete(MAX_COMMANDS)`` action, masked to the commands that exist.

Everything in the state is part of the cache key (the wire struct mirrors it), so the same
text with other candidates is another key.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from enum import StrEnum
from typing import Annotated, Any, Final, Literal

from msgspec import Meta, Struct
from pydantic import BaseModel, ConfigDict, Field, field_validator

from hintrl_schemas.base import MAX_HISTORY, HintRequestBase, OptionsBase, Prompting
from hintrl_schemas.domains.base import DomainSpec
from hintrl_schemas.wire import WireRequestBase

NAME = "text"
MAX_COMMANDS = 32
"""The most admissible commands one state may list; the trainer's action space has this
many slots. TextWorld's small games list 4 to 20."""
MAX_OBSERVATION_CHARS = 4000
MAX_COMMAND_CHARS = 200
MAX_INVENTORY_CHARS = 1000

ACTIONS: tuple[str, ...] = tuple(f"c{i}" for i in range(MAX_COMMANDS))
"""Slot names: ``c{i}`` is the i-th admissible command of the request it answers."""


def slot(index: int) -> str:
    """The action name of the ``index``-th admissible command."""
    return ACTIONS[index]


_WORD = re.compile(r"[a-z0-9]+")
STOP_WORDS = frozenset(
    [
        "a",
        "an",
        "the",
        "and",
        "or",
        "of",
        "to",
        "in",
        "on",
        "at",
        "for",
        "from",
        "with",
        "into",
        "onto",
        "then",
        "than",
        "this",
        "that",
        "these",
        "those",
        "you",
        "your",
        "it",
        "its",
        "is",
        "are",
        "be",
        "there",
        "here",
    ]
)
"""Words the mock ignores: they say nothing about which command serves the goal."""


def words(text: str) -> frozenset[str]:
    """The content words of ``text``, lower-cased (the mock rule's unit)."""
    return frozenset(w for w in _WORD.findall(text.lower()) if w not in STOP_WORDS)


def overlap_rule(goal: str, commands: Sequence[str]) -> str:
    """The mock backend's rule (the server's ``mock_rule``, and ``hint-eval``'s
    yardstick): the command sharing the most content words with ``goal``; ties (and an
    empty goal) go to the earliest in ``commands``. Deterministic, and a yardstick any model should
    beat: it knows nothing of the state."""
    wanted = words(goal)
    scores = [len(words(c) & wanted) for c in commands]
    return commands[scores.index(max(scores))]


class TextEncoding(StrEnum):
    plain = "plain"
    """The observation as given, the inventory (if any) on its own line."""


class TextAbstraction(StrEnum):
    command = "command"
    """The answer is one admissible command, written out."""


class TextOptions(OptionsBase):
    encoding: TextEncoding = TextEncoding.plain
    prompting: Prompting = Prompting.zero_shot
    abstraction: TextAbstraction = TextAbstraction.command


class TextWireOptions(Struct, frozen=True, forbid_unknown_fields=True):
    encoding: TextEncoding = TextEncoding.plain
    prompting: Prompting = Prompting.zero_shot
    abstraction: TextAbstraction = TextAbstraction.command


Command = Annotated[str, Field(min_length=1, max_length=MAX_COMMAND_CHARS)]


class TextState(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    observation: Annotated[str, Field(max_length=MAX_OBSERVATION_CHARS)] = Field(
        description="What the agent sees, in words (TextWorld's room description)."
    )
    admissible: Annotated[list[Command], Field(min_length=1, max_length=MAX_COMMANDS)] = Field(
        description="The commands allowed in this state, in the env's order; the hint is an "
        "index into this list."
    )
    inventory: Annotated[str, Field(max_length=MAX_INVENTORY_CHARS)] | None = None

    @field_validator("admissible")
    @classmethod
    def _distinct(cls, admissible: list[str]) -> list[str]:
        # Two equal commands would make an answer's index ambiguous.
        normalised = [" ".join(c.lower().split()) for c in admissible]
        if len(set(normalised)) != len(normalised):
            raise ValueError("admissible commands must be distinct (ignoring case and spaces)")
        return admissible


class TextHintRequest(HintRequestBase):
    domain: Literal["text"]
    options: TextOptions = Field(default_factory=TextOptions)
    state: TextState
    history: Annotated[list[Command], Field(max_length=MAX_HISTORY)] = Field(
        default_factory=list, description="Earlier commands, oldest first."
    )


WireCommand = Annotated[str, Meta(min_length=1, max_length=MAX_COMMAND_CHARS)]


class TextWireState(Struct, frozen=True, forbid_unknown_fields=True):
    observation: Annotated[str, Meta(max_length=MAX_OBSERVATION_CHARS)]
    admissible: Annotated[list[WireCommand], Meta(min_length=1, max_length=MAX_COMMANDS)]
    inventory: Annotated[str, Meta(max_length=MAX_INVENTORY_CHARS)] | None = None


class TextWireRequest(WireRequestBase, frozen=True, tag="text"):
    state: TextWireState
    options: TextWireOptions = TextWireOptions()
    history: Annotated[list[WireCommand], Meta(max_length=MAX_HISTORY)] = []  # noqa: RUF012 - msgspec copies it


EXAMPLE: Final[dict[str, Any]] = {
    "domain": NAME,
    "goal": "Take the brass key from the table, then unlock the chest with it.",
    "state": {
        "observation": "-= Kitchen =-\nYou are in a kitchen. There is a table with a brass "
        "key on it. A wooden chest stands in the corner. An exit leads north.",
        "admissible": ["go north", "look", "take brass key from table", "open chest"],
        "inventory": "You are carrying nothing.",
    },
    "history": ["look"],
    "options": {"encoding": "plain", "prompting": "zero_shot", "abstraction": "command"},
}

SPEC = DomainSpec(
    name=NAME,
    actions=ACTIONS,
    request_model=TextHintRequest,
    wire_model=TextWireRequest,
    options_model=TextOptions,
    example=EXAMPLE,
)
