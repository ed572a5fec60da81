"""The trainer's domains: one package each, registered as an entry point in the group
``hintrl.domains.trainer`` (``hintrl_schemas.registry``) and nowhere else.

A domain's entry point names a ``TrainerDomain`` (``rl_trainer.domains.base``). A domain is
loaded on first use, so a run of one domain imports no other's code (but ``TrainArgs``,
which shows every domain's options, loads them all).
"""

from __future__ import annotations

from hintrl_schemas import registry
from rl_trainer.domains.base import TrainerDomain, is_success

DEFAULT_DOMAIN = registry.DEFAULT_DOMAIN
"""The domain of a run that names neither a domain nor an env."""


def domain_names() -> tuple[str, ...]:
    return tuple(registry.registered(registry.TRAINER))


def get_domain(name: str) -> TrainerDomain:
    entries = registry.registered(registry.TRAINER)
    try:
        entry = entries[name]
    except KeyError:
        raise ValueError(f"unknown domain {name!r} (known: {', '.join(entries)})") from None
    return registry.load(entry, TrainerDomain)


def all_domains() -> tuple[TrainerDomain, ...]:
    return tuple(map(get_domain, domain_names()))


def domain_for_env(env_id: str) -> TrainerDomain:
    """The one registered domain that owns ``env_id``."""
    owners = [d for d in all_domains() if d.owns_env(env_id)]
    if len(owners) != 1:
        found = ", ".join(d.name for d in owners) or "none"
        raise ValueError(
            f"env {env_id!r} belongs to {found} of the domains; name one with --domain"
        )
    return owners[0]


__all__ = [
    "DEFAULT_DOMAIN",
    "TrainerDomain",
    "all_domains",
    "domain_for_env",
    "domain_names",
    "get_domain",
    "is_success",
]
