"""The trainer's domains: one module each, registered here by one line and nowhere else.

A domain module defines ``DOMAIN``, a ``TrainerDomain`` (``rl_trainer.domains.base``). The
modules are imported on first use, so a Minigrid run never imports another domain's game.
"""

from __future__ import annotations

import importlib

from rl_trainer.domains.base import TrainerDomain, is_success

_MODULES: dict[str, str] = {
    "minigrid": "rl_trainer.domains.minigrid",
    "dond": "rl_trainer.domains.dond",
    "tictactoe": "rl_trainer.domains.tictactoe",
}

DEFAULT_DOMAIN = "minigrid"
"""The domain of a run that names neither a domain nor an env."""


def domain_names() -> tuple[str, ...]:
    return tuple(_MODULES)


def get_domain(name: str) -> TrainerDomain:
    try:
        module = _MODULES[name]
    except KeyError:
        raise ValueError(f"unknown domain {name!r} (known: {', '.join(_MODULES)})") from None
    domain = importlib.import_module(module).DOMAIN
    assert isinstance(domain, TrainerDomain), module
    assert domain.name == name, module
    return domain


def domain_for_env(env_id: str) -> TrainerDomain:
    """The one registered domain that owns ``env_id``."""
    owners = [d for d in map(get_domain, _MODULES) if d.owns_env(env_id)]
    if len(owners) != 1:
        found = ", ".join(d.name for d in owners) or "none"
        raise ValueError(
            f"env {env_id!r} belongs to {found} of the domains; name one with --domain"
        )
    return owners[0]


__all__ = [
    "DEFAULT_DOMAIN",
    "TrainerDomain",
    "domain_for_env",
    "domain_names",
    "get_domain",
    "is_success",
]
