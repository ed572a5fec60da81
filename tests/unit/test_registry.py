"""Domains come from entry points; a broken registration is a clear error, not a missing
domain."""

from __future__ import annotations

from importlib.metadata import EntryPoint

import pytest

from hint_server.domains import SERVER_DOMAINS
from hintrl_schemas import DOMAINS, DomainSpec, registry
from rl_trainer.domains import domain_names


def test_the_built_in_domains_come_from_the_entry_points_on_every_side() -> None:
    names = set(registry.registered(registry.SCHEMAS))
    assert {"minigrid", "tictactoe", "dond"} <= names
    assert set(DOMAINS) == names == set(SERVER_DOMAINS) == set(domain_names())


def test_a_group_with_nothing_registered_says_how_to_register() -> None:
    with pytest.raises(registry.RegistryError, match="pip install -e"):
        registry.registered("hintrl.domains.nothing")


def test_an_entry_point_must_name_a_domain_of_its_kind_and_its_name() -> None:
    spec = "hintrl_schemas.domains.minigrid:SPEC"
    assert registry.load(EntryPoint("minigrid", spec, registry.SCHEMAS), DomainSpec).name == (
        "minigrid"
    )
    with pytest.raises(registry.RegistryError, match="registered as 'maze'"):
        registry.load(EntryPoint("maze", spec, registry.SCHEMAS), DomainSpec)
    with pytest.raises(registry.RegistryError, match="is not a DomainSpec"):
        registry.load(
            EntryPoint("minigrid", "hintrl_schemas.domains.minigrid:ACTIONS", "g"), DomainSpec
        )
