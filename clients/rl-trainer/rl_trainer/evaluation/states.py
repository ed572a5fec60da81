"""``hint-eval --states FILE...``: a hint source scored on the states a learning agent
visited (``rl-trainer train --save-states``), not on the reference policy's own path.

Each saved state carries the wire request its hint would be asked with and the oracle's
action there. The server is asked for every state with its gate open
(``X-Min-Confidence: 0``), so that each answer comes back with its confidence, and the
hints are compared with the oracle:

- by level (env id) and by stage (the early, middle and late third of the run that saw the
  state), beside the commonest-action yardstick: always the most common oracle action among
  the same states (chosen after seeing them, so a generous one);
- the model's confidence: the probability of the chosen answer in the scoring backend's
  distribution (the mean, and apart where the hint was right and where it was wrong);
- the coverage–precision curve of the confidence gate (``hint_server.gate``, the rule the
  server applies): at each threshold, the share of states answered and the agreement on
  those;
- with ``--calibrate-states``, the threshold chosen there (the least whose precision
  reaches ``--target-precision``) and confirmed on ``--states``, which never saw the choice.

Writes ``states_eval.md`` and three CSV files under ``--out`` and returns the tables.
"""

from __future__ import annotations

import itertools
import statistics
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import httpx

from hint_server.gate import sure
from hintrl_schemas import Prompting
from rl_trainer.core.saved_states import STAGES, STATES_FILE, SavedState, read_states
from rl_trainer.evaluation.core import ask, rate_columns, wilson_interval, write_csv


class StatesArgs(Protocol):
    """What this reads of ``hint-eval``'s ``EvalArgs`` (a protocol: ``evaluation.cli``
    imports this module, so this one may not import it)."""

    states: tuple[Path, ...]
    calibrate_states: tuple[Path, ...]
    target_precision: float
    min_answered: int
    encodings: tuple[str, ...] | None
    promptings: tuple[Prompting, ...] | None
    abstractions: tuple[str, ...] | None
    batch_size: int
    deadline_ms: int
    timeout_retries: int
    out: Path


THRESHOLDS = (0.0, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95)
"""The gate's thresholds on the coverage–precision curve, and the calibration's choices (a
coarse grid: a threshold fitted to the selection states' every confidence would not hold on
others)."""

Variant = tuple[str | None, str | None, str | None]
"""(encoding, prompting, abstraction); None keeps the saved request's own (or the server's
default for the domain)."""


@dataclass(frozen=True)
class Scored:
    """One saved state's hint, against its oracle action."""

    state: SavedState
    available: bool
    action: str | None
    confidence: float | None
    latency_ms: float
    reason: str | None = None
    """Why no hint, where none was available."""

    @property
    def agrees(self) -> bool:
        return self.available and self.action == self.state.oracle

    def answered_at(self, threshold: float) -> bool:
        """Whether the server's gate at ``threshold`` would show this hint."""
        return self.available and sure(self.confidence, threshold)


@dataclass(frozen=True)
class CurvePoint:
    threshold: float
    states: int
    answered: int
    agreed: int
    """Agreeing hints among those answered."""

    @property
    def coverage(self) -> float:
        return self.answered / self.states if self.states else 0.0

    @property
    def precision(self) -> float | None:
        return self.agreed / self.answered if self.answered else None


def coverage_precision(
    scored: Sequence[Scored], thresholds: Iterable[float] = THRESHOLDS
) -> list[CurvePoint]:
    """At each threshold, the states the gate would answer and how many of those agree."""
    points = []
    for t in thresholds:
        answered = [s for s in scored if s.answered_at(t)]
        points.append(CurvePoint(t, len(scored), len(answered), sum(s.agrees for s in answered)))
    return points


def choose_threshold(
    points: Sequence[CurvePoint], target: float, min_answered: int
) -> CurvePoint | None:
    """The least threshold whose precision reaches ``target`` on at least ``min_answered``
    states (the most states answered at that precision); None when none does."""
    for point in sorted(points, key=lambda p: p.threshold):
        if point.answered < min_answered:
            continue
        if point.precision is not None and point.precision >= target:
            return point
    return None


def variants(args: StatesArgs) -> list[Variant]:
    """The prompt options to score: each of the given encodings × promptings × abstractions;
    unset ones (by default all three) keep what each saved request asked for."""
    encodings: list[str | None] = list(args.encodings) if args.encodings else [None]
    promptings: list[str | None] = [p.value for p in args.promptings] if args.promptings else [None]
    abstractions: list[str | None] = list(args.abstractions) if args.abstractions else [None]
    return list(itertools.product(encodings, promptings, abstractions))


def variant_name(variant: Variant) -> str:
    return "/".join(v or "(as saved)" for v in variant) if any(variant) else "as saved"


def request_for(state: SavedState, variant: Variant, deadline_ms: int) -> dict[str, Any]:
    options = dict(state.request.get("options") or {})
    for key, value in zip(("encoding", "prompting", "abstraction"), variant, strict=True):
        if value is not None:
            options[key] = value
    request = {k: v for k, v in state.request.items() if k not in ("options", "deadline_ms")}
    if options:
        request["options"] = options
    return {**request, "deadline_ms": deadline_ms}


def score(
    client: httpx.Client, args: StatesArgs, states: Sequence[SavedState], variant: Variant
) -> list[Scored]:
    out = []
    for start in range(0, len(states), args.batch_size):
        chunk = states[start : start + args.batch_size]
        requests = [request_for(s, variant, args.deadline_ms) for s in chunk]
        for state, hint in zip(
            chunk, ask(client, requests, retries=args.timeout_retries), strict=True
        ):
            out.append(
                Scored(
                    state=state,
                    available=bool(hint["available"]),
                    action=hint.get("action_name") if hint["available"] else None,
                    confidence=hint.get("confidence") if hint["available"] else None,
                    latency_ms=float(hint.get("latency_ms") or 0.0),
                    reason=None if hint["available"] else str(hint.get("reason")),
                )
            )
    return out


# Tables --------------------------------------------------------------------------------------


def group_row(name: str, level: str, stage: str, scored: Sequence[Scored]) -> dict[str, Any]:
    """One variant on one group of states, beside the commonest-action yardstick."""
    n = len(scored)
    agreed = sum(s.agrees for s in scored)
    commonest, count = Counter(s.state.oracle for s in scored).most_common(1)[0]
    confident = [s.confidence for s in scored if s.confidence is not None]
    right = [s.confidence for s in scored if s.confidence is not None and s.agrees]
    wrong = [s.confidence for s in scored if s.confidence is not None and not s.agrees]
    return {
        "variant": name,
        "env": level,
        "stage": stage,
        "states": n,
        "answered_pct": round(100 * sum(s.available for s in scored) / n, 1),
        **rate_columns("agree", agreed, n),
        "commonest": commonest,
        **rate_columns("commonest", count, n),
        "margin_pct": round(100 * (agreed - count) / n, 1),
        "confidence": _mean(confident),
        "confidence_right": _mean(right),
        "confidence_wrong": _mean(wrong),
        "top_hints": ", ".join(
            f"{a} {c / n:.0%}"
            for a, c in Counter(s.action for s in scored if s.action).most_common(3)
        ),
        "unanswered": ", ".join(
            f"{r} {c}"
            for r, c in Counter(s.reason for s in scored if not s.available).most_common()
        ),
    }


def _mean(values: Sequence[float]) -> float | str:
    return round(statistics.fmean(values), 3) if values else ""


def group_rows(name: str, scored: Sequence[Scored]) -> list[dict[str, Any]]:
    """All states, then each level, each stage, and each level's stages."""
    levels = list(dict.fromkeys(s.state.env for s in scored))
    rows = [group_row(name, "all", "all", scored)]
    groups: list[tuple[str, str]] = [("all", stage) for stage in STAGES]
    if len(levels) > 1:
        groups += [(level, "all") for level in levels]
    groups += [(level, stage) for level in levels for stage in STAGES] if len(levels) > 1 else []
    for level, stage in groups:
        chosen = [
            s for s in scored if level in ("all", s.state.env) and stage in ("all", s.state.stage)
        ]
        if chosen:
            rows.append(group_row(name, level, stage, chosen))
    return rows


def curve_rows(name: str, points: Sequence[CurvePoint]) -> list[dict[str, Any]]:
    rows = []
    for p in points:
        low, high = wilson_interval(p.agreed, p.answered)
        rows.append(
            {
                "variant": name,
                "threshold": p.threshold,
                "states": p.states,
                "answered": p.answered,
                "coverage_pct": round(100 * p.coverage, 1),
                "precision_pct": "" if p.precision is None else round(100 * p.precision, 1),
                "precision_ci": "" if not p.answered else f"{100 * low:.0f}–{100 * high:.0f}",
                "agree_of_all_pct": round(100 * p.agreed / p.states, 1) if p.states else "",
            }
        )
    return rows


def _table(rows: Sequence[dict[str, Any]], columns: Sequence[tuple[str, str]]) -> list[str]:
    lines = ["| " + " | ".join(head for head, _ in columns) + " |", "|" + "---|" * len(columns)]
    for r in rows:
        lines.append("| " + " | ".join(str(r[key]) for _, key in columns) + " |")
    return lines


GROUP_COLUMNS = (
    ("env", "env"),
    ("stage", "stage"),
    ("states", "states"),
    ("answered %", "answered_pct"),
    ("agree %", "agree_pct"),
    ("95% CI", "agree_ci"),
    ("commonest", "commonest"),
    ("commonest %", "commonest_pct"),
    ("margin", "margin_pct"),
    ("confidence", "confidence"),
    ("when right", "confidence_right"),
    ("when wrong", "confidence_wrong"),
    ("top hints", "top_hints"),
    ("not answered", "unanswered"),
)
CURVE_COLUMNS = (
    ("threshold", "threshold"),
    ("answered", "answered"),
    ("coverage %", "coverage_pct"),
    ("precision %", "precision_pct"),
    ("95% CI", "precision_ci"),
    ("agree of all %", "agree_of_all_pct"),
)


def calibration_lines(
    name: str,
    selection: Sequence[Scored],
    heldout: Sequence[Scored],
    target: float,
    min_answered: int,
) -> list[str]:
    """The threshold chosen on the selection states, and what it gives on the held-out."""
    chosen = choose_threshold(coverage_precision(selection), target, min_answered)
    if chosen is None:
        best = max(
            (
                p
                for p in coverage_precision(selection)
                if p.precision is not None and p.answered >= min_answered
            ),
            key=lambda p: (p.precision or 0.0, p.coverage),
            default=None,
        )
        if best is None:
            return [f"{name}: no threshold answers {min_answered} or more selection states."]
        return [
            f"{name}: no threshold reaches {target:.0%} precision on the {len(selection)} "
            f"selection states; the best is {best.threshold:g}, "
            f"{100 * (best.precision or 0):.1f}% at {100 * best.coverage:.1f}% coverage."
        ]
    (confirmed,) = coverage_precision(heldout, [chosen.threshold])
    held = "none answered" if confirmed.precision is None else f"{100 * confirmed.precision:.1f}%"
    return [
        f"{name}: --min-confidence {chosen.threshold:g}, the least threshold with "
        f"{target:.0%} precision on the {len(selection)} selection states "
        f"({100 * (chosen.precision or 0):.1f}% at {100 * chosen.coverage:.1f}% coverage); on "
        f"the {len(heldout)} held-out states: {held} precision at "
        f"{100 * confirmed.coverage:.1f}% coverage."
    ]


def with_oracle(states: Sequence[SavedState]) -> list[SavedState]:
    return [s for s in states if s.oracle is not None]


def run(client: httpx.Client, args: StatesArgs) -> str:
    """``hint-eval --states``: the tables returned, the files written under ``--out``."""
    # Every answer with its confidence, whatever gate the server has: the curve is drawn here.
    client.headers["x-min-confidence"] = "0"
    for path in [*args.states, *(args.calibrate_states or ())]:
        if not (path / STATES_FILE if path.is_dir() else path).is_file():
            raise SystemExit(
                f"hint-eval: {path} is no {STATES_FILE} and holds none (rl-trainer train "
                "--save-states N writes one into its run folder)"
            )
    saved = read_states(args.states)
    states = with_oracle(saved)
    if not states:
        raise SystemExit(f"hint-eval: no saved state with an oracle action in {list(args.states)}")
    selection = with_oracle(read_states(args.calibrate_states)) if args.calibrate_states else []
    prompt = client.post("/v1/prompt", json=states[0].request)
    prompt.raise_for_status()
    model_id = prompt.json().get("model_id", "?")
    groups: list[dict[str, Any]] = []
    curves: list[dict[str, Any]] = []
    per_state: list[dict[str, Any]] = []
    lines = [
        f"Model `{model_id}`; {len(states)} saved states with an oracle action "
        f"({len(saved) - len(states)} without) from {len(args.states)} file(s). agree: the "
        "hint is the oracle's action (of all states), with a 95% Wilson interval; commonest: "
        "always the most common oracle action of the same states; margin: agree less "
        "commonest; confidence: the probability of the chosen answer (mean; apart where the "
        "hint agreed and where it did not)."
    ]
    for variant in variants(args):
        name = variant_name(variant)
        scored = score(client, args, states, variant)
        rows = group_rows(name, scored)
        points = coverage_precision(scored)
        groups += rows
        curves += curve_rows(name, points)
        per_state += [state_row(name, s) for s in scored]
        lines += ["", f"### {name}", "", *_table(rows, GROUP_COLUMNS)]
        lines += ["", "Coverage–precision (the gate at each threshold):", ""]
        lines += _table(curve_rows(name, points), CURVE_COLUMNS)
        if selection:
            chosen = score(client, args, selection, variant)
            lines += [
                "",
                *calibration_lines(name, chosen, scored, args.target_precision, args.min_answered),
            ]
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(args.out / "states_eval.csv", groups)
    write_csv(args.out / "coverage_precision.csv", curves)
    write_csv(args.out / "states_eval_states.csv", per_state)
    table = "\n".join(lines)
    (args.out / "states_eval.md").write_text(table + "\n")
    return table


def state_row(name: str, s: Scored) -> dict[str, Any]:
    return {
        "variant": name,
        "env": s.state.env,
        "seed": s.state.seed,
        "frame": s.state.frame,
        "stage": s.state.stage,
        "oracle": s.state.oracle,
        "hint": s.action or "",
        "available": int(s.available),
        "confidence": "" if s.confidence is None else s.confidence,
        "agree": int(s.agrees),
        "latency_ms": s.latency_ms,
    }
