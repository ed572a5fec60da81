"""A run's cost ledger: what its hints cost, from the schedule, the wrapper and the client.

- ``calls``: vector steps with at least one hint asked (one batched request each, or one
  local batch for the oracle sources); ``hints``: hints asked for (env steps);
- ``answers``: who answered each hint asked: ``near`` (the client's near cache, no round
  trip), ``server_cache``, ``model`` (a model or the mock computed it for this call),
  ``student`` (the server's student network answered a miss at once, issue 28: no model time
  spent on the call, though the model may label the state later, in the background, on the
  server's own account), ``local`` (the oracle, noisy or random sources), ``neutral`` (not
  shown, by reason in ``neutral_by_reason``: ``unsure`` where the student, or the server's
  confidence gate (``--min-confidence``), was below its threshold); they add up to
  ``hints``;
- ``prompt_tokens``, ``completion_tokens``, ``model_seconds``: as the servers reported them
  (their ``usage``; tokens are 0 for the mock, which has no tokenizer);
- ``estimated_cost``: the tokens at ``price_per_mtok`` (per million tokens, for a hosted
  endpoint's price; 0 when unset).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from rl_trainer.core.client import ClientStats
from rl_trainer.core.schedule import HintSchedule

_MODEL_SOURCES = ("model", "mock")


def ledger(
    schedule: HintSchedule,
    unavailable: Mapping[str, int],
    client: ClientStats | None,
    price_per_mtok: float,
) -> dict[str, Any]:
    neutral = sum(unavailable.values())
    answers = {
        "near": 0,
        "server_cache": 0,
        "model": 0,
        "student": 0,
        "local": 0,
        "neutral": neutral,
    }
    tokens = {"prompt_tokens": 0, "completion_tokens": 0}
    model_seconds = 0.0
    if client is None:
        answers["local"] = schedule.asked - neutral
    else:
        answers["near"] = client.near_hits
        answers["server_cache"] = client.sources["cache"]
        answers["model"] = sum(client.sources[s] for s in _MODEL_SOURCES)
        answers["student"] = client.sources["student"]
        tokens = {k: int(client.usage.get(k, 0)) for k in tokens}
        model_seconds = client.usage.get("model_ms", 0.0) / 1000
    total_tokens = sum(tokens.values())
    return {
        "calls": schedule.calls,
        "hints": schedule.asked,
        "answers": answers,
        "neutral_by_reason": dict(sorted(unavailable.items())),
        **tokens,
        "total_tokens": total_tokens,
        "model_seconds": round(model_seconds, 3),
        "price_per_mtok": price_per_mtok,
        "estimated_cost": round(total_tokens / 1e6 * price_per_mtok, 6),
        "requests_sent": None if client is None else client.sent,
        "models": {} if client is None else dict(client.models),
    }


def ledger_rows(summaries: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    """The ledger's figures averaged over the runs (seeds) of one method."""
    ledgers = [s["ledger"] for s in summaries if "ledger" in s]
    if not ledgers:
        return {}
    n = len(ledgers)
    out = {
        "calls": sum(x["calls"] for x in ledgers) / n,
        "hints": sum(x["hints"] for x in ledgers) / n,
        "total_tokens": sum(x["total_tokens"] for x in ledgers) / n,
        "model_seconds": sum(x["model_seconds"] for x in ledgers) / n,
        "estimated_cost": sum(x["estimated_cost"] for x in ledgers) / n,
    }
    for kind in ("near", "server_cache", "model", "student", "local", "neutral"):
        # .get: ledgers written before the student (issue 28) have no such answers
        out[kind] = sum(x["answers"].get(kind, 0) for x in ledgers) / n
    return out


def ledger_table(groups: Sequence[tuple[str, str, str, Sequence[Mapping[str, Any]]]]) -> str:
    """The report's cost table: one row per (env, algo, method), averaged over its seeds;
    empty when no run has a ledger. A student column only where some run's server student
    answered (issue 28), so that the table of runs without one stays as it was."""
    rows = [(env, algo, method, ledger_rows(s)) for env, algo, method, s in groups]
    rows = [r for r in rows if r[3]]
    if not rows:
        return ""
    student = any(row["student"] > 0 for *_, row in rows)
    counts: tuple[str, ...] = ("calls", "hints", "near", "server_cache", "model")
    counts += ("student", "local", "neutral") if student else ("local", "neutral")
    heads = " | ".join(_HEADS.get(k, k) for k in counts)
    lines = [
        f"| env | algo | method | {heads} | tokens | model s | est. cost |",
        "|---|---|---|" + "---:|" * (len(counts) + 3),
    ]
    for env, algo, method, row in rows:
        cells = [f"{row[k]:,.0f}" for k in counts]
        cells += [f"{row['total_tokens']:,.0f}", f"{row['model_seconds']:,.1f}"]
        cells.append(f"{row['estimated_cost']:.4f}")
        lines.append(f"| {env} | {algo} | {method} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


_HEADS = {"server_cache": "server cache"}
