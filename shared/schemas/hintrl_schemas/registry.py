"""Domains are found through entry points, so that a package of its own can add one.

Each side of a domain registers one object under its side's group (``SCHEMAS``, ``SERVER``,
``TRAINER``), named by the domain's wire name; hintrl's own domains are registered the same
way, in its ``pyproject.toml``. For example, a distribution's ``entry_points.txt``::

    [hintrl.domains.schemas]
    maze = "maze_hints.schemas:SPEC"
    [hintrl.domains.server]
    maze = "maze_hints.server:DOMAIN"
    [hintrl.domains.trainer]
    maze = "maze_hints.trainer:DOMAIN"
"""

from __future__ import annotations

from importlib.metadata import EntryPoint, entry_points
from typing import TypeVar

SCHEMAS = "hintrl.domains.schemas"
"""A ``hintrl_schemas.DomainSpec``: the domain's request models, options and actions."""
SERVER = "hintrl.domains.server"
"""A ``hint_server.domains.ServerDomain``: prompt wording, encoders, answers, mock rule."""
TRAINER = "hintrl.domains.trainer"
"""An ``rl_trainer.domains.TrainerDomain``: envs, oracle, wire state, features."""

T = TypeVar("T")
DEFAULT_DOMAIN = "minigrid"
"""Listed first wherever domains are listed (the prompt lab opens on it, errors name it
first), and the trainer's domain when a run names neither a domain nor an env. Entry points
come in the installer's order, which is alphabetical for hatch."""


class RegistryError(RuntimeError):
    """The installed domains are missing or inconsistent."""


def registered(group: str) -> dict[str, EntryPoint]:
    """The entry points of ``group`` by domain name: ``DEFAULT_DOMAIN`` first, then the
    others in the order they were installed."""
    found: dict[str, EntryPoint] = {}
    for entry in entry_points(group=group):
        if entry.name in found and found[entry.name].value != entry.value:
            raise RegistryError(
                f"two packages register domain {entry.name!r} in {group}: "
                f"{found[entry.name].value} and {entry.value}"
            )
        found.setdefault(entry.name, entry)
    if DEFAULT_DOMAIN in found:
        found = {DEFAULT_DOMAIN: found[DEFAULT_DOMAIN]} | found
    if not found:
        raise RegistryError(
            f"no domains are registered in {group}: install hintrl (pip install -e .) so that "
            "its entry points exist"
        )
    return found


def load(entry: EntryPoint, kind: type[T]) -> T:
    """The object ``entry`` names, checked to be a ``kind`` named like its entry point."""
    value = entry.load()
    if not isinstance(value, kind):
        raise RegistryError(f"{entry.value} ({entry.group}) is not a {kind.__name__}")
    name = getattr(value, "name", None)
    if name != entry.name:
        raise RegistryError(f"{entry.value} is named {name!r}, registered as {entry.name!r}")
    return value


def load_all(group: str, kind: type[T]) -> dict[str, T]:
    return {name: load(entry, kind) for name, entry in registered(group).items()}
