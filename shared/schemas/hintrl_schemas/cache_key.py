"""The cache key: one hash of everything that can change an answer.

The key is the BLAKE2b-128 of the canonical JSON (sorted keys, no spaces, UTF-8) of the
request's wire form (``deadline_ms`` cleared: it changes how long a caller waits, never the
answer) and the answering model's identity, under a prefix that names the key scheme. A
pydantic request is first converted to its wire form, so both paths give the same key.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from typing import Any

import msgspec

from hintrl_schemas.base import SCHEMA_VERSION, HintRequestBase
from hintrl_schemas.domains import DOMAINS
from hintrl_schemas.wire import WireRequestBase

KEY_PREFIX = f"hintrl:v{SCHEMA_VERSION}:"

_canonical = msgspec.json.Encoder(order="sorted")


def canonical_json(value: Any) -> bytes:
    return _canonical.encode(value)


def to_wire(request: HintRequestBase) -> WireRequestBase:
    """The wire struct of a validated pydantic request."""
    return msgspec.json.decode(request.model_dump_json(), type=DOMAINS[request.domain].wire_model)


def cache_key(
    request: WireRequestBase | HintRequestBase,
    *,
    model_id: str,
    template_version: str,
    decoding: Mapping[str, Any],
) -> str:
    wire = request if isinstance(request, WireRequestBase) else to_wire(request)
    payload = {
        "schema": SCHEMA_VERSION,
        "request": msgspec.structs.replace(wire, deadline_ms=None),
        "model": model_id,
        "template": template_version,
        "decoding": decoding,
    }
    digest = hashlib.blake2b(canonical_json(payload), digest_size=16).hexdigest()
    return KEY_PREFIX + digest
