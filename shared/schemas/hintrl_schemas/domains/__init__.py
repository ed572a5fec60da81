"""The registry of domains: every installed ``DomainSpec`` (``hintrl_schemas.registry``).

To add a domain: write its module (a request model with a ``domain`` literal, its options
and wire structs, its action set, an example, a ``SPEC``) and register its ``SPEC`` as an
entry point in the group ``hintrl.domains.schemas``. The request unions below are built from
what is registered; the core reads these and never names a domain.
"""

from __future__ import annotations

import functools
import operator
from typing import TYPE_CHECKING, Annotated, Any

from pydantic import Field

from hintrl_schemas import registry
from hintrl_schemas.domains.base import DomainSpec

DOMAINS: dict[str, DomainSpec] = registry.load_all(registry.SCHEMAS, DomainSpec)


def _union(models: list[type[Any]]) -> Any:
    return functools.reduce(operator.or_, models)


if TYPE_CHECKING:
    from hintrl_schemas.base import HintRequestBase
    from hintrl_schemas.wire import WireRequestBase

    HintRequest = HintRequestBase
    WireRequest = WireRequestBase
else:
    _requests = [spec.request_model for spec in DOMAINS.values()]
    HintRequest = (
        Annotated[_union(_requests), Field(discriminator="domain")]
        if len(_requests) > 1
        else _requests[0]
    )
    """A request for one hint; ``domain`` (required) selects the model that validates the
    rest."""

    WireRequest = _union([spec.wire_model for spec in DOMAINS.values()])
    """The same union for the hot path's decoder (``hintrl_schemas.wire``)."""


__all__ = ["DOMAINS", "DomainSpec", "HintRequest", "WireRequest"]
