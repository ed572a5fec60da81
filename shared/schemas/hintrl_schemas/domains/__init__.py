"""The registry of domains: one module per domain, registered here and nowhere else.

To add a domain: write its module (a request model with a ``domain`` literal, its options
and wire structs, its action set, an example, a ``SPEC``), then add its request types to the
two unions and its ``SPEC`` to ``DOMAINS`` below. The core reads these and never names a domain.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from hintrl_schemas.domains import dond, minigrid, tictactoe
from hintrl_schemas.domains.base import DomainSpec
from hintrl_schemas.domains.dond import DondHintRequest, DondWireRequest
from hintrl_schemas.domains.minigrid import MinigridHintRequest, MinigridWireRequest
from hintrl_schemas.domains.tictactoe import TicTacToeHintRequest, TicTacToeWireRequest

HintRequest = Annotated[
    MinigridHintRequest | TicTacToeHintRequest | DondHintRequest, Field(discriminator="domain")
]
"""A request for one hint; ``domain`` (required) selects the model that validates the rest."""

WireRequest = MinigridWireRequest | TicTacToeWireRequest | DondWireRequest
"""The same union for the hot path's decoder (``hintrl_schemas.wire``)."""

DOMAINS: dict[str, DomainSpec] = {
    spec.name: spec for spec in (minigrid.SPEC, tictactoe.SPEC, dond.SPEC)
}


__all__ = ["DOMAINS", "DomainSpec", "HintRequest", "WireRequest"]
