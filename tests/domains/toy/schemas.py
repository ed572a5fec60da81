"""The walk's wire contract: an agent on a line of cells walks to its goal cell."""

from __future__ import annotations

from enum import StrEnum
from typing import Annotated, Any, Final, Literal

from msgspec import Meta, Struct
from pydantic import BaseModel, ConfigDict, Field

from hintrl_schemas.base import MAX_HISTORY, HintRequestBase, OptionsBase, Prompting
from hintrl_schemas.domains.base import DomainSpec
from hintrl_schemas.wire import WireRequestBase

NAME = "walk"
CELLS = 5
ACTIONS: tuple[str, ...] = ("left", "right")
Action = Literal["left", "right"]


class WalkEncoding(StrEnum):
    numbers = "numbers"


class WalkAbstraction(StrEnum):
    primitive = "primitive"


class WalkOptions(OptionsBase):
    encoding: WalkEncoding = WalkEncoding.numbers
    prompting: Prompting = Prompting.zero_shot
    abstraction: WalkAbstraction = WalkAbstraction.primitive


class WalkWireOptions(Struct, frozen=True, forbid_unknown_fields=True):
    encoding: WalkEncoding = WalkEncoding.numbers
    prompting: Prompting = Prompting.zero_shot
    abstraction: WalkAbstraction = WalkAbstraction.primitive


Cell = Annotated[int, Field(ge=0, lt=CELLS, strict=True)]


class WalkState(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    position: Cell
    goal: Cell


class WalkHintRequest(HintRequestBase):
    domain: Literal["walk"]
    options: WalkOptions = Field(default_factory=WalkOptions)
    state: WalkState
    history: Annotated[list[Action], Field(max_length=MAX_HISTORY)] = Field(default_factory=list)


WireCell = Annotated[int, Meta(ge=0, lt=CELLS)]


class WalkWireState(Struct, frozen=True, forbid_unknown_fields=True):
    position: WireCell
    goal: WireCell


class WalkWireRequest(WireRequestBase, frozen=True, tag="walk"):
    state: WalkWireState
    options: WalkWireOptions = WalkWireOptions()
    history: Annotated[list[Action], Meta(max_length=MAX_HISTORY)] = []  # noqa: RUF012 - msgspec copies it


EXAMPLE: Final[dict[str, Any]] = {
    "domain": NAME,
    "state": {"position": 1, "goal": 3},
    "history": ["right"],
    "options": {"encoding": "numbers", "prompting": "zero_shot", "abstraction": "primitive"},
}

SPEC = DomainSpec(
    name=NAME,
    actions=ACTIONS,
    request_model=WalkHintRequest,
    wire_model=WalkWireRequest,
    options_model=WalkOptions,
    example=EXAMPLE,
)
