"""``hint-eval --domain text``: how often the server's hint is the oracle's next command.

States come from following each env's oracle (TextWorld's walkthrough) from a seeded reset,
``--max-states`` at most per episode; for ``textworld:DIR``, seeds 0 to n-1 play each of the
folder's n games once (``TextWorldEnv``). An env that is not a text env is evaluated through
the same settings that train on it, ``--text-describer``, ``--text-actions`` and
``--text-oracle`` (``TextEnvOptions``, the domain's ``eval_options`` too). Every prompt
variant is asked in every state.

Reported per variant: agreement (the hint is the oracle's command) and validity (a hint
came back at all: an answer outside the admissible commands is the neutral hint), each with
its 95% Wilson interval; and two yardsticks on the same states: uniform over the admissible
commands (its exact expectation) and the mock's rule (the command sharing most words with
the goal).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import httpx

from hintrl_schemas.domains.text import overlap_rule
from rl_trainer.domains.base import wire_request
from rl_trainer.domains.text import DOMAIN, TextEnvOptions
from rl_trainer.domains.text.wrapper import decode_wire
from rl_trainer.evaluation.core import ask, median_latency, rate_columns, write_csv


@dataclass(frozen=True)
class Visited:
    """A state on the oracle's path, with what a request needs and the oracle's slot."""

    env_id: str
    seed: int
    step: int
    state: dict[str, Any]
    goal: str
    history: tuple[str, ...]
    oracle: int


def oracle_states(
    env_ids: tuple[str, ...],
    seeds: tuple[int, ...],
    max_states: int,
    history: int,
    options: TextEnvOptions | None = None,
) -> list[Visited]:
    """The states on the oracle's path, each env made with ``options`` (unset: the
    defaults)."""
    from rl_trainer.domains import get_domain

    domain = get_domain("text")
    visited: list[Visited] = []
    for env_id in env_ids:
        env = domain.make_env(env_id, oracle=True, options=options)
        for seed in seeds:
            obs, info = env.reset(seed=seed)
            past: list[str] = []
            for step in range(max_states):
                oracle = info.get("oracle_action")
                if oracle is None:
                    break
                state = decode_wire(obs["wire"])
                recent = tuple(past[-history:]) if history else ()
                visited.append(Visited(env_id, seed, step, state, info["goal"], recent, oracle))
                past.append(state["admissible"][oracle])
                obs, _, terminated, truncated, info = env.step(oracle)
                if terminated or truncated:
                    break
        env.close()
    return visited


def evaluate_text(
    client: httpx.Client,
    states: list[Visited],
    variants: list[dict[str, str]],
    *,
    batch_size: int,
    retries: int,
    deadline_ms: int,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The table's rows (one per variant, then the yardsticks) and every hint's row."""
    n = len(states)
    rows: list[dict[str, Any]] = []
    hints_rows: list[dict[str, Any]] = []
    for options in variants:
        requests = [
            wire_request(
                "text",
                v.state,
                v.goal,
                history=v.history,
                options=options,
                deadline_ms=deadline_ms,
            )
            for v in states
        ]
        hints: list[dict[str, Any]] = []
        for start in range(0, n, batch_size):
            hints += ask(client, requests[start : start + batch_size], retries=retries)
        agree = sum(
            bool(h["available"]) and h["action"] == v.oracle
            for h, v in zip(hints, states, strict=True)
        )
        valid = sum(bool(h["available"]) for h in hints)
        label = "/".join(options.values())
        rows.append(
            {
                "variant": label,
                "states": n,
                **rate_columns("agreement", agree, n),
                **rate_columns("valid", valid, n),
                "median_latency_ms": median_latency([h["latency_ms"] for h in hints]),
            }
        )
        for h, v in zip(hints, states, strict=True):
            hints_rows.append(
                {
                    "variant": label,
                    "env": v.env_id,
                    "seed": v.seed,
                    "step": v.step,
                    "oracle": v.state["admissible"][v.oracle],
                    "hint": v.state["admissible"][h["action"]] if h["available"] else "",
                    "reason": h.get("reason") or "",
                }
            )
    uniform = sum(1 / len(v.state["admissible"]) for v in states)
    mock = sum(
        v.state["admissible"].index(overlap_rule(v.goal, v.state["admissible"])) == v.oracle
        for v in states
    )
    for label, hits in (("uniform over admissible", uniform), ("mock rule (goal words)", mock)):
        rows.append(
            {
                "variant": label,
                "states": n,
                **rate_columns("agreement", hits, n),
                **rate_columns("valid", n, n),
                "median_latency_ms": "",
            }
        )
    return rows, hints_rows


def markdown(rows: list[dict[str, Any]]) -> str:
    head = "| variant | states | agreement % (95% CI) | valid % (95% CI) | median ms |"
    lines = [head, "|---|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(
            f"| {r['variant']} | {r['states']} | {r['agreement_pct']} ({r['agreement_ci']}) | "
            f"{r['valid_pct']} ({r['valid_ci']}) | {r['median_latency_ms']} |"
        )
    return "\n".join(lines)


def run_text(client: httpx.Client, args: Any) -> str:
    """``hint-eval --domain text`` (``args`` is ``rl_trainer.evaluation.cli.EvalArgs``)."""
    from rl_trainer.domains.text.demo import ENV_ID

    env_ids = tuple(args.envs) or (ENV_ID,)
    options: TextEnvOptions = DOMAIN.options_from(args, TextEnvOptions)
    try:
        states = oracle_states(env_ids, args.env_seeds(), args.max_states, args.history, options)
    except ValueError as error:  # a bad describer, action list or oracle: the user's to fix
        raise SystemExit(f"hint-eval: {error}") from None
    if not states:
        raise SystemExit("hint-eval: the oracle gave no states on these envs and seeds")
    variants = [
        {"encoding": e, "prompting": p, "abstraction": a} for e, p, a in args.variants("text")
    ]
    rows, hints = evaluate_text(
        client,
        states,
        variants,
        batch_size=args.batch_size,
        retries=args.timeout_retries,
        deadline_ms=args.deadline_ms,
    )
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(args.out / "text_eval.csv", rows)
    write_csv(args.out / "text_hints.csv", hints)
    first = wire_request("text", states[0].state, states[0].goal, deadline_ms=1000)
    model = client.post("/v1/prompt", json=first).json()["model_id"]
    hooks = [
        f"{flag} {value}"
        for flag, value in (
            ("--text-describer", options.text_describer),
            ("--text-actions", options.text_actions),
            ("--text-oracle", options.text_oracle),
        )
        if value
    ]
    header = (
        f"Model `{model}`; {len(states)} states on the oracle's path in {', '.join(env_ids)} "
        f"(seeds {', '.join(map(str, args.env_seeds()))}, at most {args.max_states} per "
        f"episode{''.join(f'; {h}' for h in hooks)}). Agreement: the hint is the oracle's "
        "next command.\n\n"
    )
    table = header + markdown(rows) + "\n"
    (args.out / "text_eval.md").write_text(table)
    return table
