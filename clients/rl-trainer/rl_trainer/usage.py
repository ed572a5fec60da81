"""Settings no run can start with, found before anything starts (a server, an env, a model).

``rl-trainer`` prints a ``UsageError`` as one line and exits with status 2: an unknown env,
domain or choice, an adapter folder that is not there, a server URL that is not one. A
sweep's YAML is checked the same way, run by run, with the file named.
"""

from __future__ import annotations

import dataclasses
import types
import typing
import urllib.parse
from collections.abc import Iterable, Sequence
from enum import Enum
from functools import cache
from typing import Any, Literal

from rl_trainer.config import foreign_options
from rl_trainer.resolution import domain_of, resolved
from rl_trainer.running.settings import server_urls
from rl_trainer.train import TrainArgs


class UsageError(ValueError):
    """The user's input, not the program, is wrong: one line says what and what is known."""


def check_train_args(args: TrainArgs, where: str = "") -> None:
    """Raises ``UsageError`` for the first setting of ``args`` no run can start with;
    ``where`` (a sweep's file and method) comes first in its message."""
    prefix = f"{where}: " if where else ""
    try:
        _check_choices(args)
        args = resolved(args)
        _check_env(str(args.domain), str(args.env), domain_of(args).options_from(args))
        _check_server_urls(server_urls(args))
        if args.checkpoint_every is not None and args.checkpoint_every < 0:
            raise UsageError(f"--checkpoint-every {args.checkpoint_every} is below 0")
        if args.save_states < 0:
            raise UsageError(f"--save-states {args.save_states}: a number of states, 0 for none")
        if not 0 <= args.hint_quality_sample <= 1:
            raise UsageError(f"--hint-quality-sample {args.hint_quality_sample} is not in [0, 1]")
        if args.adapter is not None and not args.adapter.is_dir():
            raise UsageError(f"--adapter {args.adapter}: no such folder")
        _check_student(args)
        _check_gate(args)
    except ValueError as exc:  # resolved()'s own checks say what is known
        raise UsageError(f"{prefix}{exc}") from None


PRIOR_SETTINGS = (
    "prior_follow",
    "prior_speed",
    "prior_gate",
    "prior_decay",
    "prior_decay_unit",
    "prior_floor",
)
KICKSTART_SETTINGS = (
    "kickstart_weight",
    "kickstart_decay",
    "kickstart_floor",
    "kickstart_teacher",
    "kickstart_preset",
)


def check_nothing_ignored(args: TrainArgs) -> None:
    """Raises ``UsageError`` for a flag ``rl-trainer train`` was given that the run would
    ignore (a sweep's shared settings may name what only some of its methods use, so this
    is for the command line)."""
    args = resolved(args)
    given = _given(args)
    if args.hints == "none" and args.hint_use != "observation":
        raise UsageError(
            f"--hint-use {args.hint_use} takes hints: --hints none trains the baseline"
        )
    for mode, names in (("prior", PRIOR_SETTINGS), ("kickstart", KICKSTART_SETTINGS)):
        unused = [n for n in names if n in given]
        if unused and (args.hints == "none" or mode not in args.hint_use):
            flags = ", ".join(f"--{_flag(n)}" for n in unused)
            raise UsageError(f"{flags}: for --hint-use {mode}, not {args.hint_use}")
    if "prior_decay_unit" in given and args.prior_decay == 0:
        raise UsageError("--prior-decay-unit: for a --prior-decay above 0 (the head start stays)")
    domain = domain_of(args)
    foreign = foreign_options(args, domain)
    if foreign:
        flags = ", ".join(f"--{_flag(n)}" for n in foreign)
        raise UsageError(f"{flags}: not an option of domain {domain.name}")
    if args.hint_input != "flat" and (domain.has_action_masks or args.algo == "reinforce"):
        where = f"domain {domain.name}" if domain.has_action_masks else "--algo reinforce"
        raise UsageError(f"--hint-input {args.hint_input}: {where} takes the flat input only")


def _given(args: TrainArgs) -> set[str]:
    """The settings of ``args`` away from their defaults."""
    return {
        f.name
        for f in dataclasses.fields(args)
        if f.default is not dataclasses.MISSING and getattr(args, f.name) != f.default
    }


def _check_gate(args: TrainArgs) -> None:
    """The confidence gate is the hint server's: it gates LLM hints only."""
    if args.min_confidence is None:
        return
    if args.hints != "llm":
        raise UsageError(f"--min-confidence is for --hints llm, not --hints {args.hints}")
    if not 0 <= args.min_confidence <= 1:
        raise UsageError(f"--min-confidence {args.min_confidence} is not in [0, 1]")


def _check_student(args: TrainArgs) -> None:
    """``--student`` is the local server's: the trainer starts that one, so it can ask for
    it; a server someone else runs has its student on or off as its operator chose."""
    if args.student_min_confidence is not None:
        if not args.student:
            raise UsageError("--student-min-confidence is for --student")
        if not 0 <= args.student_min_confidence <= 1:
            raise UsageError(
                f"--student-min-confidence {args.student_min_confidence} is not in [0, 1]"
            )
    if not args.student:
        return
    if args.hints != "llm":
        raise UsageError(
            f"--student is for --hints llm (it learns the model's hints), not --hints {args.hints}"
        )
    if server_urls(args):
        raise UsageError(
            "--student is for the hint server the trainer starts, not one named by --server: "
            "that server's operator turns its student on with HINT_STUDENT=1"
        )


def check_choice_flags(argv: Sequence[str]) -> None:
    """``rl-trainer train``'s choice flags (``--algo``, ``--hint-use``, ...), checked before
    tyro parses them, so that a bad value is one line like every other usage error here
    (tyro would draw a box over several)."""
    if not argv or argv[0] != "train":
        return
    flags: dict[str, tuple[object, ...]] = {}
    for name, hint in _field_types().items():
        enum = _enum_of(hint)
        choices = _choices(hint) or (tuple(m.value for m in enum) if enum else None)
        if choices is not None:
            optional = type(None) in typing.get_args(hint)
            flags[f"--{_flag(name)}"] = (*choices, "None") if optional else choices
    for i, arg in enumerate(argv):
        flag, equals, value = arg.partition("=")
        flag = "--" + _flag(flag[2:]) if flag.startswith("--") else flag  # tyro takes both
        if flag not in flags:
            continue
        given = value if equals else (argv[i + 1] if i + 1 < len(argv) else None)
        if given is not None and given not in {str(c) for c in flags[flag]}:
            known = _listed(c for c in flags[flag] if c != "None")
            raise UsageError(f"{flag} {given!r} is not one of {known}")


@cache
def _field_types() -> dict[str, Any]:
    return typing.get_type_hints(TrainArgs)


def _choices(hint: Any) -> tuple[object, ...] | None:
    """The values a ``Literal`` field (or an optional one) may take; None for other fields."""
    origin = typing.get_origin(hint)
    if origin is Literal:
        return typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        members = [_choices(a) for a in typing.get_args(hint) if a is not type(None)]
        if members and all(m is not None for m in members):
            return tuple(v for m in members if m is not None for v in m)
    return None


def _check_choices(args: TrainArgs) -> None:
    """A sweep's YAML gives plain strings: each must be one of its field's choices."""
    for name, hint in _field_types().items():
        value = getattr(args, name)
        if value is None:
            continue
        choices = _choices(hint)
        if choices is not None and value not in choices:
            raise UsageError(f"--{_flag(name)} {value!r} is not one of {_listed(choices)}")
        enum = _enum_of(hint)
        if enum is not None and value not in {m.value for m in enum}:
            known = _listed(m.value for m in enum)
            raise UsageError(f"--{_flag(name)} {value!r} is not one of {known}")


def _enum_of(hint: Any) -> type[Enum] | None:
    candidates = typing.get_args(hint) if typing.get_origin(hint) else (hint,)
    for c in candidates:
        if isinstance(c, type) and issubclass(c, Enum):
            return c
    return None


def _flag(name: str) -> str:
    return name.replace("_", "-")


def _listed(values: Iterable[object]) -> str:
    return ", ".join(str(v) for v in values)


@cache
def _check_env(domain_name: str, env_id: str, options: Any) -> None:
    """The env can be made with the run's env options, and reset (once per env and options:
    a sweep names each many times). A reset runs the user's code that a generic domain's
    options name (the text domain's describer and actions)."""
    import gymnasium

    from rl_trainer.domains import get_domain

    domain = get_domain(domain_name)
    if not domain.takes(env_id):
        raise UsageError(f"domain {domain_name} has no env {env_id!r}")
    try:
        env = domain.make_env(env_id, options=options)
        try:
            env.reset(seed=0)
        finally:
            env.close()
    except gymnasium.error.Error as exc:
        raise UsageError(f"unknown env {env_id!r} for domain {domain_name}: {exc}") from None


def _check_server_urls(urls: Iterable[str]) -> None:
    for url in urls:
        try:
            parts = urllib.parse.urlsplit(url)
            ok = parts.scheme in ("http", "https") and bool(parts.hostname)
            parts.port  # noqa: B018 - raises ValueError for a port that is not a number
        except ValueError:
            ok = False
        if not ok:
            raise UsageError(
                f"--server {url!r} is not a hint server URL (like http://127.0.0.1:8000)"
            )
