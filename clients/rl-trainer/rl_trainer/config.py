"""Settings that come from the domains: each domain declares its options once, in its
``env_options`` dataclass, and they appear in ``TrainArgs`` (so on the command line and in a
sweep's YAML) under the same names, e.g. Minigrid's ``--mission-tokens`` or TicTacToe's
``--opponent``.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import itertools
import textwrap
import typing
from collections.abc import Callable
from typing import Annotated, Any, TypeVar

import tyro

from hintrl_schemas.registry import RegistryError
from rl_trainer.domains import TrainerDomain, all_domains

T = TypeVar("T")


def field_docstrings(cls: type[Any]) -> dict[str, str]:
    """The docstring under each field of a dataclass's source, by field name."""
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    except (OSError, TypeError):  # no source (built at run time): no help text
        return {}
    docs: dict[str, str] = {}
    body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
    for node, following in itertools.pairwise(body):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and isinstance(following, ast.Expr)
            and isinstance(following.value, ast.Constant)
            and isinstance(following.value.value, str)
        ):
            docs[node.target.id] = inspect.cleandoc(following.value.value)
    return docs


def _env_options(domain: TrainerDomain) -> type[Any]:
    return domain.env_options


def with_domain_options(
    cls: type[T], options_of: Callable[[TrainerDomain], type[Any]] = _env_options
) -> type[T]:
    """``cls`` (a dataclass) with one more field per option of each registered domain
    (its ``env_options``, or the dataclass ``options_of`` picks, e.g. ``eval_options``).

    An option two domains both declare, with the same type, is one field; a clash of types,
    or with a field of ``cls``, is an error. The subclass takes ``cls``'s name and module, so
    that its instances pickle (sweeps, SubprocVecEnv, Ray).
    """
    core = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    declared: dict[str, tuple[str, Any, Any]] = {}
    extra: list[tuple[str, Any, Any]] = []
    for domain in all_domains():
        options = options_of(domain)
        types = typing.get_type_hints(options)
        docs = field_docstrings(options)
        for option in dataclasses.fields(options):
            kind = types[option.name]
            if option.name in core:
                raise RegistryError(
                    f"domain {domain.name}'s option {option.name!r} is also a core setting"
                )
            default_value = _default_of(option)
            if option.name in declared:
                owner, owner_kind, owner_default = declared[option.name]
                if owner_kind != kind or owner_default != default_value:
                    what = "types" if owner_kind != kind else "defaults"
                    raise RegistryError(
                        f"domains {owner} and {domain.name} both have an option "
                        f"{option.name!r}, of different {what}"
                    )
                continue
            declared[option.name] = (domain.name, kind, default_value)
            help_text = f"{domain.name}: {docs.get(option.name, option.name)}"
            default: Any = (
                dataclasses.field(default_factory=option.default_factory)
                if option.default_factory is not dataclasses.MISSING
                else dataclasses.field(default=option.default)
            )
            extra.append((option.name, Annotated[kind, tyro.conf.arg(help=help_text)], default))
    extended = dataclasses.make_dataclass(cls.__name__, extra, bases=(cls,))
    extended.__module__ = cls.__module__
    extended.__qualname__ = cls.__qualname__
    extended.__doc__ = cls.__doc__
    return typing.cast(type[T], extended)


def _default_of(option: dataclasses.Field[Any]) -> Any:
    if option.default_factory is not dataclasses.MISSING:
        return option.default_factory()
    return option.default


def foreign_options(
    settings: object,
    domain: TrainerDomain,
    options_of: Callable[[TrainerDomain], type[Any]] = _env_options,
) -> list[str]:
    """The options of other domains that ``settings`` set away from their defaults: ``domain``
    would ignore them (``--opponent`` on a Minigrid run)."""
    own = {f.name for f in dataclasses.fields(options_of(domain))}
    given = []
    for other in all_domains():
        for option in dataclasses.fields(options_of(other)):
            if option.name in own or option.name in given or not hasattr(settings, option.name):
                continue
            if getattr(settings, option.name) != _default_of(option):
                given.append(option.name)
    return given
