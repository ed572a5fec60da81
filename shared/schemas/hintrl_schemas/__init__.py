"""The hintrl wire contract: request and hint models, domains, and the cache key.

Both the hint server and the RL trainer import this package; it depends on pydantic and
orjson only, so a client can speak the protocol without the server's dependencies.
"""

from hintrl_schemas.base import (
    SCHEMA_VERSION,
    Hint,
    HintSource,
    OptionsBase,
    Prompting,
    UnavailableReason,
)
from hintrl_schemas.cache_key import cache_key
from hintrl_schemas.domains import DOMAINS, DomainSpec, HintRequest
from hintrl_schemas.protocol import (
    ErrorDetail,
    ErrorResponse,
    HintBatchRequest,
    HintBatchResponse,
    PromptResponse,
    StudentStatus,
)

__all__ = [
    "DOMAINS",
    "SCHEMA_VERSION",
    "DomainSpec",
    "ErrorDetail",
    "ErrorResponse",
    "Hint",
    "HintBatchRequest",
    "HintBatchResponse",
    "HintRequest",
    "HintSource",
    "OptionsBase",
    "PromptResponse",
    "Prompting",
    "StudentStatus",
    "UnavailableReason",
    "cache_key",
]
