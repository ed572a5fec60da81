"""``hint-eval``: how good are the server's hints? (the thesis's RQ1)

Rolls out the BabyAI bot on each env with fixed seeds, asks the server for a hint in every
visited state in each (encoding × prompting × abstraction) variant, and compares the hint
with the bot's action. Writes ``hint_eval.md`` and ``hint_eval.csv`` under ``--out`` and
prints the table. Without ``--server`` it starts a local hint server on its defaults.
"""

from __future__ import annotations

import csv
import itertools
import statistics
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import tyro

from hintrl_schemas import Abstraction, Encoding, Prompting
from hintrl_schemas.domains.minigrid import ACTIONS
from rl_trainer.local_server import local_hint_server, local_server_args
from rl_trainer.minigrid_env import hint_request, make_env

DEFAULT_ENVS = ("BabyAI-GoToObj-v0", "BabyAI-OpenDoor-v0", "BabyAI-PickupLoc-v0")


@dataclass
class EvalArgs:
    """Hint quality against the BabyAI bot, per prompt variant."""

    envs: tuple[str, ...] = DEFAULT_ENVS
    """Minigrid/BabyAI env ids."""
    episodes: int = 2
    """Bot episodes per env, with seeds 0, 1, ..."""
    max_states: int = 8
    """States per episode at most (the first ones the bot visits)."""
    history: int = 4
    """Recent actions in each request (the p of the thesis)."""
    encodings: tuple[Encoding, ...] = tuple(Encoding)
    promptings: tuple[Prompting, ...] = tuple(Prompting)
    abstractions: tuple[Abstraction, ...] = tuple(Abstraction)
    batch_size: int = 8
    """Requests per POST /v1/hints."""
    deadline_ms: int = 60_000
    """Per hint; generous, since quality is measured here, not speed."""
    server: str | None = None
    """Base URL of a hint server; unset starts a local one."""
    backend: str | None = None
    """The local server's backend (mock, transformers, ...); unset: its default, the
    embedded model."""
    out: Path = Path("runs/hint-eval")


@dataclass(frozen=True)
class Visit:
    env_id: str
    request: dict[str, Any]
    bot_action: str


@dataclass
class VariantResult:
    encoding: str
    prompting: str
    abstraction: str
    env_id: str
    n: int = 0
    valid: int = 0
    agree: int = 0
    actions: Counter[str] = field(default_factory=Counter)
    reasons: Counter[str] = field(default_factory=Counter)
    latency_ms: list[float] = field(default_factory=list)
    prompt_tokens: list[int] = field(default_factory=list)


def bot_visits(env_id: str, episodes: int, max_states: int, history: int) -> list[Visit]:
    env = make_env(env_id, oracle=True)
    visits = []
    for seed in range(episodes):
        obs, info = env.reset(seed=seed)
        past: list[str] = []
        for _ in range(max_states):
            action = info["oracle_action"]
            visits.append(
                Visit(
                    env_id,
                    hint_request(obs, info["mission"], history=past[-history:]),
                    ACTIONS[action],
                )
            )
            past.append(ACTIONS[action])
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
    env.close()
    return visits


def evaluate(client: httpx.Client, args: EvalArgs, visits: Sequence[Visit]) -> list[VariantResult]:
    results: dict[tuple[str, ...], VariantResult] = {}
    variants = itertools.product(args.encodings, args.promptings, args.abstractions)
    for encoding, prompting, abstraction in variants:
        options = {"encoding": encoding, "prompting": prompting, "abstraction": abstraction}
        for start in range(0, len(visits), args.batch_size):
            chunk = visits[start : start + args.batch_size]
            requests = [
                {**v.request, "options": options, "deadline_ms": args.deadline_ms} for v in chunk
            ]
            response = client.post("/v1/hints", json={"requests": requests})
            response.raise_for_status()
            for visit, request, hint in zip(chunk, requests, response.json()["hints"], strict=True):
                key = (encoding.value, prompting.value, abstraction.value, visit.env_id)
                result = results.setdefault(key, VariantResult(*key))
                result.n += 1
                result.latency_ms.append(hint["latency_ms"])
                if hint["available"]:
                    result.valid += 1
                    result.actions[hint["action_name"]] += 1
                    result.agree += hint["action_name"] == visit.bot_action
                else:
                    result.reasons[hint["reason"]] += 1
                prompt = client.post("/v1/prompt", json=request).json()
                if prompt.get("prompt_tokens") is not None:
                    result.prompt_tokens.append(prompt["prompt_tokens"])
    return list(results.values())


def _merge(results: Sequence[VariantResult]) -> VariantResult:
    first = results[0]
    merged = VariantResult(first.encoding, first.prompting, first.abstraction, "all")
    for r in results:
        merged.n += r.n
        merged.valid += r.valid
        merged.agree += r.agree
        merged.actions += r.actions
        merged.reasons += r.reasons
        merged.latency_ms += r.latency_ms
        merged.prompt_tokens += r.prompt_tokens
    return merged


def _row(r: VariantResult) -> dict[str, Any]:
    top = ", ".join(f"{a} {c / max(r.valid, 1):.0%}" for a, c in r.actions.most_common(3))
    return {
        "encoding": r.encoding,
        "prompting": r.prompting,
        "abstraction": r.abstraction,
        "env": r.env_id,
        "states": r.n,
        "valid_pct": round(100 * r.valid / r.n, 1),
        "agree_pct": round(100 * r.agree / r.n, 1),
        "top_actions": top,
        "unavailable": ", ".join(f"{k} {v}" for k, v in r.reasons.most_common()),
        "latency_ms_p50": round(statistics.median(r.latency_ms), 1),
        "prompt_tokens": round(statistics.mean(r.prompt_tokens)) if r.prompt_tokens else "",
    }


def markdown(rows: Sequence[dict[str, Any]]) -> str:
    head = ["encoding", "prompting", "abstraction", "states", "valid %", "agree %"]
    head += ["top actions", "unavailable", "latency p50 ms", "prompt tokens"]
    keys = ["encoding", "prompting", "abstraction", "states", "valid_pct", "agree_pct"]
    keys += ["top_actions", "unavailable", "latency_ms_p50", "prompt_tokens"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(str(row[k]) for k in keys) + " |" for row in rows]
    return "\n".join(lines)


def run(args: EvalArgs) -> str:
    visits = [
        v
        for env_id in args.envs
        for v in bot_visits(env_id, args.episodes, args.max_states, args.history)
    ]
    if args.server is None:
        with local_hint_server(local_server_args(args.backend)) as url:
            return _evaluate_at(url, args, visits)
    return _evaluate_at(args.server, args, visits)


def _evaluate_at(url: str, args: EvalArgs, visits: Sequence[Visit]) -> str:
    with httpx.Client(base_url=url, timeout=args.deadline_ms / 1000 + 30) as client:
        results = evaluate(client, args, visits)
        model_id = client.post("/v1/prompt", json=visits[0].request).json()["model_id"]
    by_variant: dict[tuple[str, str, str], list[VariantResult]] = {}
    for r in results:
        by_variant.setdefault((r.encoding, r.prompting, r.abstraction), []).append(r)
    overall = [_row(_merge(rs)) for rs in by_variant.values()]
    args.out.mkdir(parents=True, exist_ok=True)
    with (args.out / "hint_eval.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(overall[0]))
        writer.writeheader()
        writer.writerows([_row(r) for r in results] + overall)
    envs = ", ".join(args.envs)
    table = (
        f"Model `{model_id}`; {len(visits)} bot states from {envs} "
        f"({args.episodes} episodes each, seeds from 0, at most {args.max_states} states each). "
        "valid: an allowed action came back; agree: it is the bot's action (of all states).\n\n"
        + markdown(overall)
    )
    (args.out / "hint_eval.md").write_text(table + "\n")
    return table


def main() -> None:
    print(run(tyro.cli(EvalArgs)))
