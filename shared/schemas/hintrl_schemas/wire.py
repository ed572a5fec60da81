"""The hot path's decoder: msgspec structs that mirror the pydantic request models.

pydantic stays the contract (OpenAPI, error messages, clients, and the validation of every
state that reaches a model). The hint routes decode bodies into these structs instead, which
validate every small field but leave a domain's bulky arrays (Minigrid's 7×7×3 image) as raw
JSON with the white space taken out. For an array of integers that is its canonical JSON, so
the cache key can be computed without building 147 Python objects per state: decoding
64 Minigrid states takes about a tenth of pydantic's time here.

A state is validated in full by pydantic when it misses the cache, before any model sees it.
A hit needs no validation: an entry is written only for a request that was validated, under a
key made from the same canonical bytes. A body the structs reject is validated again by
pydantic, which writes the error (or accepts what the structs were stricter about).
"""

from __future__ import annotations

from typing import Annotated

from msgspec import Meta, Raw, Struct
from msgspec.structs import force_setattr

from hintrl_schemas.base import MAX_DEADLINE_MS, MAX_GOAL_CHARS

Goal = Annotated[str, Meta(max_length=MAX_GOAL_CHARS)]
Deadline = Annotated[int, Meta(ge=1, le=MAX_DEADLINE_MS)]


class WireRequestBase(
    Struct, frozen=True, kw_only=True, forbid_unknown_fields=True, tag_field="domain"
):
    """Fields every domain's wire request has; a domain adds ``options``, ``state`` and
    ``history`` (and its tag, the value of ``domain``)."""

    goal: Goal = ""
    deadline_ms: Deadline | None = None


_WHITESPACE = b" \t\r\n"


def canonical_raw(struct: Struct, field: str) -> None:
    """Replace a raw JSON field by its canonical form (exact for arrays of integers)."""
    raw = getattr(struct, field)
    force_setattr(struct, field, Raw(bytes(raw).translate(None, _WHITESPACE)))
