"""The cache key: one hash of everything that can change an answer.

The key is the BLAKE2b-128 of the canonical JSON (sorted keys, no spaces, UTF-8; orjson's
output, which is the same in every process and Python version) of the request's meaningful
fields and the answering model's identity, under a prefix that names the key scheme.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from typing import Any

import orjson

from hintrl_schemas.base import SCHEMA_VERSION, HintRequestBase

KEY_PREFIX = f"hintrl:v{SCHEMA_VERSION}:"

# deadline_ms changes how long a caller waits, never the answer.
_NOT_IN_KEY = {"deadline_ms"}


def canonical_json(value: Any) -> bytes:
    return orjson.dumps(value, option=orjson.OPT_SORT_KEYS)


def cache_key(
    request: HintRequestBase,
    *,
    model_id: str,
    template_version: str,
    decoding: Mapping[str, Any],
) -> str:
    payload = {
        "schema": SCHEMA_VERSION,
        "request": request.model_dump(mode="json", exclude=_NOT_IN_KEY),
        "model": model_id,
        "template": template_version,
        "decoding": dict(decoding),
    }
    digest = hashlib.blake2b(canonical_json(payload), digest_size=16).hexdigest()
    return KEY_PREFIX + digest
