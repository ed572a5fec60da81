"""The registry of domains: one module per domain, registered here and nowhere else.

To add a domain: write its module (a request model with a ``domain`` literal and its wire
struct, its action set, its encoders, a ``SPEC``), add both request types to ``HintRequest``
and ``WireRequest`` and its ``SPEC`` to ``DOMAINS``. The core reads both and never names a domain.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from hintrl_schemas.domains import minigrid
from hintrl_schemas.domains.base import DomainSpec
from hintrl_schemas.domains.minigrid import MinigridHintRequest, MinigridWireRequest

HintRequest = Annotated[MinigridHintRequest, Field(discriminator="domain")]
"""A request for one hint; ``domain`` selects the state model that validates ``state``."""

WireRequest = MinigridWireRequest
"""The same union for the hot path's decoder (``hintrl_schemas.wire``)."""

DOMAINS: dict[str, DomainSpec] = {spec.name: spec for spec in (minigrid.SPEC,)}


__all__ = ["DOMAINS", "DomainSpec", "HintRequest", "WireRequest"]
