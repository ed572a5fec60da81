"""Server-side parts of each domain: prompt wording, encoders, answers and the mock's rule.

One module per domain, registered here; the service, the prompt renderer, the parser and the
backends look domains up by name and never name one.
"""

from __future__ import annotations

from typing import Any

from hint_server.domains import dond, minigrid, tictactoe
from hint_server.domains.base import ServerDomain

SERVER_DOMAINS: dict[str, ServerDomain[Any]] = {
    d.name: d for d in (minigrid.DOMAIN, tictactoe.DOMAIN, dond.DOMAIN)
}


def server_domain(name: str) -> ServerDomain[Any]:
    return SERVER_DOMAINS[name]


__all__ = ["SERVER_DOMAINS", "ServerDomain", "server_domain"]
