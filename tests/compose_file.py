"""docker-compose.yml read as Docker Compose reads it, and its services as local commands.

No Docker engine runs on the test machines, so the tests read the compose file themselves:
``${VAR}``, ``${VAR:-default}`` and ``$$`` are interpolated as Compose does, and
``LocalNetwork`` maps what a container would see (service host names, container ports, the
per-container ``HOSTNAME``) onto loopback ports of processes started here.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).parents[1]
COMPOSE_FILE = ROOT / "docker-compose.yml"

_VARIABLE = re.compile(r"\$(?:\$|\{(?P<name>[A-Za-z_][A-Za-z0-9_]*)(?::-(?P<default>[^}]*))?\})")


def interpolate(value: Any, env: Mapping[str, str], seen: set[str] | None = None) -> Any:
    """Compose's interpolation of every string in ``value``; ``seen`` collects the names."""
    if isinstance(value, str):

        def substitute(match: re.Match[str]) -> str:
            name = match["name"]
            if name is None:
                return "$"  # $$: a literal $, left to the container's shell
            if seen is not None:
                seen.add(name)
            given = env.get(name)
            if given:
                return given
            return match["default"] or ""

        return _VARIABLE.sub(substitute, value)
    if isinstance(value, list):
        return [interpolate(v, env, seen) for v in value]
    if isinstance(value, dict):
        return {k: interpolate(v, env, seen) for k, v in value.items()}
    return value


def raw_compose() -> dict[str, Any]:
    loaded: dict[str, Any] = yaml.safe_load(COMPOSE_FILE.read_text())
    return loaded


def load_compose(env: Mapping[str, str] | None = None) -> dict[str, Any]:
    compose: dict[str, Any] = interpolate(raw_compose(), env or {})
    return compose


def variables_used() -> set[str]:
    seen: set[str] = set()
    interpolate(raw_compose(), {}, seen)
    return seen


def environment(service: Mapping[str, Any]) -> dict[str, str]:
    """A service's ``environment``, as a mapping (Compose also allows a list of K=V)."""
    env = service.get("environment") or {}
    if isinstance(env, list):
        env = dict(item.split("=", 1) for item in env)
    return {str(k): "" if v is None else str(v) for k, v in env.items()}


@dataclass
class LocalNetwork:
    """Service ``name:port`` addresses, as loopback ports of local processes."""

    ports: dict[tuple[str, int], int] = field(default_factory=dict)

    def expose(self, service: str, container_port: int, local_port: int) -> None:
        self.ports[(service, container_port)] = local_port

    def localize(self, text: str, own: str | None = None) -> str:
        """``text`` with each ``//service:port`` (and, inside service ``own``, each
        ``//127.0.0.1:port``) pointing at the local process that stands for it."""
        for (service, container_port), local_port in self.ports.items():
            hosts = [re.escape(service)]
            if service == own:
                hosts += [r"127\.0\.0\.1", "localhost"]
            text = re.sub(
                rf"(?<=//)(?:{'|'.join(hosts)}):{container_port}\b",
                f"127.0.0.1:{local_port}",
                text,
            )
        return text
