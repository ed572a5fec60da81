"""``hint-eval --domain dond``: Deal-or-No-Deal hint quality on the curated dataset (the
thesis's Table 5.9: 100 contexts, 85% agreement for Llama3-70B).

The contexts are ``dond-dataset``'s (``rl_trainer.domains.dond.dataset``): built on its defaults, or
read from ``--dond-dataset``. Each prompt variant is asked for a hint in every context, and
the hint is compared with the context's expert act (``dond_dataset.agreement``):

- valid: a legal act with an allocation within the counts (anything else is the neutral
  hint, ``reason: invalid_output``, or another unavailable hint);
- act: the hint's act type is the expert's;
- exact: the act and its allocation are the expert's (the same flat action).

Each figure is a % of all contexts with a 95% Wilson interval, overall and per expert act.
Beside the variants, the trivial hints on the same contexts, as exact expectations per
context: a uniform legal action, a uniform legal act type (then a uniform allocation for
PROPOSE), and always the most common expert act (a uniform allocation for PROPOSE). The
partner-blind rule is the mock backend's answer: run with ``--backend mock`` for its row.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx

from hintrl_schemas.domains.dond import (
    Act,
    DondState,
    allocations_within,
    decode_action,
    legal_actions,
    legal_acts,
)
from rl_trainer.domains.dond.dataset import DatasetArgs, agreement, build, load
from rl_trainer.evaluation.core import ask, median_latency, rate_columns, write_csv

METRICS = ("valid", "act", "exact")
Context = Mapping[str, Any]


@dataclass
class Scores:
    """One hinting policy (a variant or a baseline) on a set of contexts; ``hits`` are sums
    of per-context figures (0/1 for a hint, a probability for a baseline), by group."""

    name: str
    counts: Counter[str] = field(default_factory=Counter)
    hits: dict[str, dict[str, float]] = field(default_factory=dict)
    latency_ms: list[float] = field(default_factory=list)
    reasons: Counter[str] = field(default_factory=Counter)

    def add(self, context: Context, figures: Mapping[str, float]) -> None:
        for group in ("all", context["expert"]["act_type"]):
            self.counts[group] += 1
            totals = self.hits.setdefault(group, dict.fromkeys(METRICS, 0.0))
            for metric in METRICS:
                totals[metric] += float(figures[metric])


def _state(context: Context) -> Any:
    return DondState.model_validate(context["state"]).negotiation()


def _allocation_share(context: Context, act: Act) -> float:
    """The chance that a uniform allocation for ``act`` is the expert's, when the expert's
    act is ``act``: 1 for any act but PROPOSE (its allocation follows from the state)."""
    if act is not Act.PROPOSE:
        return 1.0
    return 1.0 / len(allocations_within(tuple(context["state"]["counts"])))


def uniform_action(context: Context) -> dict[str, float]:
    """A uniform legal action (the flat action set, so mostly proposals)."""
    legal = legal_actions(_state(context))
    expert = context["expert"]
    same_act = [i for i in legal if decode_action(i)[0].value == expert["act_type"]]
    return {"valid": 1.0, "act": len(same_act) / len(legal), "exact": 1.0 / len(legal)}


def uniform_act(context: Context) -> dict[str, float]:
    """A uniform legal act type, then a uniform allocation within the counts for PROPOSE."""
    acts = legal_acts(_state(context))
    expert = Act(context["expert"]["act_type"])
    p_act = (expert in acts) / len(acts)
    return {"valid": 1.0, "act": p_act, "exact": p_act * _allocation_share(context, expert)}


def constant_act(act: Act) -> Callable[[Context], dict[str, float]]:
    """Always ``act`` (a uniform allocation for PROPOSE); ``act`` is legal in every
    context where it is the expert's, and counted invalid where it is not legal."""

    def figures(context: Context) -> dict[str, float]:
        legal = act in legal_acts(_state(context))
        same = legal and context["expert"]["act_type"] == act.value
        share = _allocation_share(context, act)
        return {"valid": float(legal), "act": float(same), "exact": same * share}

    return figures


def baselines(contexts: Sequence[Context]) -> list[Scores]:
    common = Act(Counter(c["expert"]["act_type"] for c in contexts).most_common(1)[0][0])
    rules: list[tuple[str, Callable[[Context], dict[str, float]]]] = [
        ("baseline: uniform legal action", uniform_action),
        ("baseline: uniform legal act", uniform_act),
        (f"baseline: always {common.value}", constant_act(common)),
    ]
    out = []
    for name, rule in rules:
        scores = Scores(name)
        for context in contexts:
            scores.add(context, rule(context))
        out.append(scores)
    return out


def summary(scores: Scores) -> list[dict[str, Any]]:
    """One row per group: all contexts, then each expert act."""
    rows = []
    for group in ["all", *sorted(g for g in scores.counts if g != "all")]:
        n = scores.counts[group]
        row: dict[str, Any] = {"variant": scores.name, "expert_act": group, "contexts": n}
        for metric in METRICS:
            row |= rate_columns(metric, scores.hits[group][metric], n)
        row["latency_ms_p50"] = median_latency(scores.latency_ms)
        row["unavailable"] = ", ".join(f"{k} {v}" for k, v in scores.reasons.most_common())
        rows.append(row)
    return rows


def markdown(rows: Sequence[dict[str, Any]]) -> str:
    """Every policy over all contexts, then its act and exact agreement per expert act."""
    head = ["variant", "contexts", "valid %", "act agreement %", "exact agreement %"]
    head += ["latency p50 ms"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in (r for r in rows if r["expert_act"] == "all"):
        cells = [r["variant"], r["contexts"]]
        cells += [f"{r[m + '_pct']} ({r[m + '_ci']})" for m in METRICS]
        cells.append(r["latency_ms_p50"])
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    groups = sorted({r["expert_act"] for r in rows} - {"all"})
    head = ["variant", *(f"{g} act / exact %" for g in groups)]
    lines += ["", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    by_variant: dict[str, dict[str, dict[str, Any]]] = {}
    for r in rows:
        by_variant.setdefault(r["variant"], {})[r["expert_act"]] = r
    for name, groups_of in by_variant.items():
        cells = [name]
        for g in groups:
            got = groups_of.get(g)
            cells.append(
                f"{got['act_pct']} / {got['exact_pct']} (n={got['contexts']})" if got else "—"
            )
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def evaluate_dond(
    client: httpx.Client,
    contexts: Sequence[Context],
    variants: Sequence[dict[str, Any]],
    *,
    deadline_ms: int,
    batch_size: int,
    retries: int,
    out: Path,
) -> str:
    """Every variant (a dict of options) on ``contexts``, beside the trivial hints; the
    table returned, ``dond_eval.csv`` and ``dond_eval_contexts.csv`` written under ``out``."""
    from rl_trainer.domains.base import wire_request

    rows = [row for scores in baselines(contexts) for row in summary(scores)]
    context_rows: list[dict[str, Any]] = []
    for options in variants:
        name = "/".join(str(v) for v in options.values())
        scores = Scores(name)
        for start in range(0, len(contexts), batch_size):
            chunk = contexts[start : start + batch_size]
            requests = [
                wire_request("dond", dict(c["state"]), "", options=options, deadline_ms=deadline_ms)
                for c in chunk
            ]
            hints = ask(client, requests, retries=retries)
            for context, hint in zip(chunk, hints, strict=True):
                action = hint["action"] if hint["available"] else None
                figures = agreement(context, action)
                scores.add(context, figures)
                scores.latency_ms.append(hint["latency_ms"])
                if action is None:
                    scores.reasons[str(hint.get("reason") or "unknown")] += 1
                context_rows.append(
                    {"variant": name, "id": context["id"], "expert": context["expert"]}
                    | {"hint": hint.get("action_name") or "", "reason": hint.get("reason") or ""}
                    | {m: int(v) for m, v in figures.items()}
                    | {"confidence": hint.get("confidence") or "", "latency_ms": hint["latency_ms"]}
                )
        rows += summary(scores)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "dond_eval.csv", rows)
    if context_rows:
        for row in context_rows:
            row["expert"] = row["expert"]["action_name"]
        write_csv(out / "dond_eval_contexts.csv", context_rows)
    return markdown(rows)


def dond_contexts(path: Path | None, limit: int | None) -> list[dict[str, Any]]:
    """The dataset's contexts (``path``, else built on ``DatasetArgs``' defaults), the first
    ``limit`` of them when given."""
    contexts = load(path) if path is not None else build(DatasetArgs())
    return contexts[:limit] if limit is not None else contexts


def run_dond(client: httpx.Client, args: Any) -> str:
    """``hint-eval --domain dond`` (``args`` is ``rl_trainer.evaluation.cli.EvalArgs``)."""
    from rl_trainer.domains.base import wire_request

    contexts = dond_contexts(args.dond_dataset, args.dond_contexts)
    variants = [
        {"encoding": e, "prompting": p, "abstraction": a} for e, p, a in args.variants("dond")
    ]
    table = evaluate_dond(
        client,
        contexts,
        variants,
        deadline_ms=args.deadline_ms,
        batch_size=args.batch_size,
        retries=args.timeout_retries,
        out=args.out,
    )
    first = wire_request("dond", dict(contexts[0]["state"]), "", deadline_ms=1000)
    model_id = client.post("/v1/prompt", json=first).json()["model_id"]
    acts = Counter(c["expert"]["act_type"] for c in contexts)
    source = args.dond_dataset or "dond-dataset's defaults (seed 0, the heuristic partner)"
    header = (
        f"Model `{model_id}`; {len(contexts)} contexts from {source} "
        f"(expert acts: {', '.join(f'{a} {n}' for a, n in acts.most_common())}). Variants are "
        "encoding/prompting/abstraction. valid: a legal act within the counts; act: the "
        "expert's act type; exact: its act and allocation. Each: % of contexts (95% Wilson "
        "interval); the baselines are exact expectations per context.\n\n"
    )
    (args.out / "dond_eval.md").write_text(header + table + "\n")
    return header + table
