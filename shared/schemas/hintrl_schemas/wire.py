"""The hot path's decoder: msgspec structs that mirror the pydantic request models.

pydantic stays the contract (OpenAPI, error messages, clients, and the validation of every
state that reaches a model). The hint routes decode bodies into these structs instead, which
validate every small field but leave a domain's bulky arrays (Minigrid's 7×7×3 image) as raw
JSON in canonical form (``canonical_bytes``), so the cache key can be computed without
building 147 Python objects per state: decoding 64 Minigrid states takes about a tenth of
pydantic's time here.

A state is validated in full by pydantic when it misses the cache, before any model sees it.
A hit needs no validation: an entry is written only for a request that was validated, under a
key made from the same canonical bytes. A body the structs reject is validated again by
pydantic, which writes the error (or accepts what the structs were stricter about).
"""

from __future__ import annotations

from typing import Annotated

import msgspec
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
_INTEGER_ARRAY = b"0123456789-,[]"
_canonical = msgspec.json.Encoder(order="sorted")


def canonical_bytes(raw: bytes) -> bytes:
    """The canonical JSON (sorted keys, no white space, UTF-8, shortest numbers) of one
    JSON document.

    An array of integers (the hot path: Minigrid's image) is canonical once its white space
    is gone, since white space means nothing outside strings; two ``bytes.translate`` calls
    tell it apart. Anything else (a string, a fraction, an exponent, a literal, an object) is
    decoded and encoded again, which keeps each string exactly as written.
    """
    compact = raw.translate(None, _WHITESPACE)
    if compact.translate(None, _INTEGER_ARRAY):
        return _canonical.encode(msgspec.json.decode(raw))
    return compact


def canonical_raw(struct: Struct, field: str) -> None:
    """Replace a raw JSON field of ``struct`` by its canonical form (``canonical_bytes``)."""
    raw = getattr(struct, field)
    force_setattr(struct, field, Raw(canonical_bytes(bytes(raw))))
