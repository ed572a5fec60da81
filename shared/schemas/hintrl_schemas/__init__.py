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

# Minigrid's option types under their old, domain-less names, for code written before each
# domain had its own (the trainer's flags); new code reads its domain's module.
from hintrl_schemas.domains.minigrid import MinigridAbstraction as Abstraction
from hintrl_schemas.domains.minigrid import MinigridEncoding as Encoding
from hintrl_schemas.domains.minigrid import MinigridOptions as HintOptions
from hintrl_schemas.protocol import (
    ErrorDetail,
    ErrorResponse,
    HintBatchRequest,
    HintBatchResponse,
    PromptResponse,
)

__all__ = [
    "DOMAINS",
    "SCHEMA_VERSION",
    "Abstraction",
    "DomainSpec",
    "Encoding",
    "ErrorDetail",
    "ErrorResponse",
    "Hint",
    "HintBatchRequest",
    "HintBatchResponse",
    "HintOptions",
    "HintRequest",
    "HintSource",
    "OptionsBase",
    "PromptResponse",
    "Prompting",
    "UnavailableReason",
    "cache_key",
]
