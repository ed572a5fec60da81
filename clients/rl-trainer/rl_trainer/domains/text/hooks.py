"""A user's code that a text run names as ``module:attribute`` (``--env``,
``--text-describer``, ``--text-actions``, ``--text-oracle``), found with one clear error.

The error is a ``ValueError``, so that ``rl-trainer`` refuses the run in one line before
anything starts (``rl_trainer.usage``).

>>> named("json:decoder.JSONDecoder", "--text-describer").__name__
'JSONDecoder'
>>> named("json:loadz", "--text-oracle")
Traceback (most recent call last):
...
ValueError: --text-oracle 'json:loadz': module 'json' has no attribute 'loadz'
>>> named("jsn:loads", "--text-actions")
Traceback (most recent call last):
...
ValueError: --text-actions 'jsn:loads': no module named 'jsn'
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable, Mapping, Sequence
from typing import Any

Describer = Callable[[Any, Mapping[str, Any]], "str | tuple[str, str]"]
"""(an env's observation, its info) → the state in words, or (those words, the goal)."""
TextOracle = Callable[[str, Sequence[str], Mapping[str, Any]], "str | None"]
"""(the state in words, its admissible commands, the env's info) → the command to hint, or
None for no hint."""


def named(name: str, flag: str) -> Any:
    """What ``name`` (``module:attribute``, the attribute dotted or not) names; ``flag`` says
    which setting gave it, for the error."""
    module, colon, attribute = name.partition(":")
    if not (colon and module and attribute):
        raise ValueError(f"{flag} {name!r} is not module:attribute")
    imported(module, name, flag)  # a missing module, named as the error says it
    try:
        return pkgutil.resolve_name(name)
    except AttributeError as exc:  # "module 'm' has no attribute 'a'"
        raise ValueError(f"{flag} {name!r}: {exc}") from None


def imported(module: str, name: str, flag: str) -> Any:
    """``module``, imported for ``flag``'s value ``name``."""
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        # The module itself, or one it imports: the error names which.
        raise ValueError(f"{flag} {name!r}: no module named {exc.name!r}") from None


def named_callable(name: str, flag: str) -> Callable[..., Any]:
    found = named(name, flag)
    if not callable(found):
        kind = type(found).__name__
        raise ValueError(f"{flag} {name!r} is not a function (it is of type {kind})")
    function: Callable[..., Any] = found
    return function
