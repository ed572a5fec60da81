"""Server-side parts of each domain: prompt wording, encoders, answers and the mock's rule.

One package or module per domain, registered as an entry point in the group
``hintrl.domains.server`` (``hintrl_schemas.registry``); the service, the prompt renderer,
the parser and the backends look domains up by name and never name one.
"""

from __future__ import annotations

from typing import Any

from hint_server.domains.base import ServerDomain
from hintrl_schemas import DOMAINS, registry

SERVER_DOMAINS: dict[str, ServerDomain[Any]] = registry.load_all(
    registry.SERVER,
    ServerDomain,  # type: ignore[type-abstract]
)

_missing = sorted(set(DOMAINS) - set(SERVER_DOMAINS))
if _missing:
    raise registry.RegistryError(
        f"domains {_missing} have a wire contract but no server part ({registry.SERVER})"
    )


def server_domain(name: str) -> ServerDomain[Any]:
    return SERVER_DOMAINS[name]


__all__ = ["SERVER_DOMAINS", "ServerDomain", "server_domain"]
