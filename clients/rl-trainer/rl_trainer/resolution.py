"""``TrainArgs`` resolved: the domain and the env filled in, and the choices no run can start
with refused before one does (a ``ValueError`` saying what is known)."""

from __future__ import annotations

from dataclasses import replace

from hintrl_schemas import DOMAINS
from rl_trainer.algos.hint_use import check_hint_use
from rl_trainer.domains import DEFAULT_DOMAIN, TrainerDomain, domain_for_env, get_domain
from rl_trainer.train import TrainArgs


def resolved(args: TrainArgs) -> TrainArgs:
    """``args`` with the domain and the env filled in."""
    if args.domain is not None:
        domain = get_domain(args.domain)
    elif args.env is not None:
        domain = domain_for_env(args.env)
    else:
        domain = get_domain(DEFAULT_DOMAIN)
    if args.hint_encoding not in domain.hint_encoders:
        known = ", ".join(domain.hint_encoders)
        raise ValueError(
            f"domain {domain.name} has no hint encoding {args.hint_encoding!r} (known: {known})"
        )
    check_prompt_options(args, domain.name)
    check_hint_use(
        args.hint_use,
        args.algo,
        args.hint_encoding,
        args.hints,
        follow=args.prior_follow,
        kickstart_weight=args.kickstart_weight,
        kickstart_decay=args.kickstart_decay,
        prior_decay=args.prior_decay,
    )
    return replace(args, domain=domain.name, env=args.env or domain.default_env)


def check_prompt_options(args: TrainArgs, domain: str) -> None:
    """Refuse, before a run starts, an encoding or abstraction the domain's server would
    answer with a 422 on every hint."""
    spec = DOMAINS[domain]
    for option, value, known in (
        ("encoding", args.encoding, spec.encodings),
        ("abstraction", args.abstraction, spec.abstractions),
    ):
        if value is not None and value not in known:
            raise ValueError(
                f"domain {domain} has no {option} {value!r} (known: {', '.join(known)})"
            )


def domain_of(args: TrainArgs) -> TrainerDomain:
    return get_domain(resolved(args).domain or DEFAULT_DOMAIN)
