"""``hint-eval --student-labels N`` on Minigrid: can the student hinter stand in for the
model? (issue 28)

The server's student learns the model's answers online and answers misses at once; this
measures it alone, in-process, on bot states:

1. the model's hint on N bot states of training seeds (0, 1, ..., each on every env in turn)
   and on M of held-out seeds (from ``HELDOUT_SEED``), in one prompt variant; a neutral hint
   gives no label;
2. a fresh ``hint_server.student.Student`` trained on the labels in order, in batches of
   ``--batch-size`` as the server trains it, with its "student = teacher" agreement (counted
   before each label trains it) over its last ``RECENT`` labels at 250, 500, 1000, ... labels;
3. on the held-out states: the model, the student (at confidence 0 and at the server's
   default), uniform chance and always forward, each against the bot, and the student
   against the model.

Each state is labelled once (a repeated state is drawn once, as the server's cache asks the
model once per state) and no held-out state is a label state. Writes ``student_eval.md``,
``student_eval_curve.csv``, ``student_eval.csv`` and ``student_eval_states.csv`` (one row per
held-out state) under ``--out``.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import httpx

from hintrl_schemas import DOMAINS
from rl_trainer.domains.minigrid import DOMAIN as MINIGRID
from rl_trainer.domains.minigrid import MinigridEvalOptions
from rl_trainer.domains.minigrid.evaluate import (
    Visit,
    bot_visits,
    envs_of,
    hints_in_batches,
    observation_of,
    observations_of,
    uniform_agreement,
)
from rl_trainer.domains.minigrid.evaluate import run as evaluate_variants
from rl_trainer.evaluation.core import rate_columns, write_csv

if TYPE_CHECKING:
    import numpy as np

    from hint_server.student import Student
    from rl_trainer.evaluation.cli import EvalArgs

DOMAIN = "minigrid"
HELDOUT_SEED = 10_000
"""Held-out states come from seeds 10000, 10001, ...; label states from seeds below."""
FIRST_CHECKPOINT = 250
"""The agreement curve's first point; then every doubling, and the last label."""


@dataclass(frozen=True)
class Labelled:
    """A bot state, its validated request's student input, and the model's hint there."""

    visit: Visit
    features: np.ndarray
    mask: Sequence[bool] | None
    model: str | None
    """The model's action, by name; None for a neutral hint (no label)."""


def one_variant(args: EvalArgs) -> dict[str, str]:
    """The prompt options given on the command line; the server's defaults fill the rest.

    One variant, not the grid: the student learns the answers of one prompt.
    """
    args.variants(DOMAIN)  # an option the domain lacks fails here
    if len(observations_of(args)) != 1:
        raise SystemExit("hint-eval --student-labels uses one variant: one --observation")
    promptings = [p.value for p in args.promptings] if args.promptings else None
    given = {
        "encoding": args.encodings,
        "prompting": promptings,
        "abstraction": args.abstractions,
    }
    options = {}
    for name, values in given.items():
        if values is None:
            continue
        if len(values) != 1:
            raise SystemExit(f"hint-eval --student-labels uses one variant: one --{name}s")
        options[name] = values[0]
    return options


def draw(args: EvalArgs, seeds: Iterable[int], n: int, seen: set[str]) -> list[Visit]:
    """The first ``n`` bot states, seed by seed, each seed on every env in turn (so that the
    labels' order mixes the envs), leaving out the states in ``seen`` and adding the drawn
    ones to it."""
    out: list[Visit] = []
    observation = observation_of(args)
    for seed in seeds:
        for env_id in envs_of(args):
            for visit in bot_visits(env_id, [seed], args.max_states, args.history, observation):
                key = json.dumps(visit.request, sort_keys=True)
                if key not in seen:
                    seen.add(key)
                    out.append(visit)
                    if len(out) == n:
                        return out
    raise SystemExit(f"hint-eval: only {len(out)} bot states on these seeds; {n} were asked")


def label(
    client: httpx.Client, args: EvalArgs, visits: Sequence[Visit], options: dict[str, str]
) -> list[Labelled]:
    """The model's hint on each state, with the student's input for it."""
    from hint_server.domains import server_domain

    domain = server_domain(DOMAIN)
    model = DOMAINS[DOMAIN].request_model
    out = []
    for visit, request, hint in hints_in_batches(client, args, visits, options):
        if hint["source"] == "student" or hint.get("reason") == "unsure":
            raise SystemExit(
                "hint-eval --student-labels needs the model's own hints: this server "
                "answers misses with its student (start it without --student)"
            )
        validated = model.model_validate(request)
        features = domain.student_features(validated)
        assert features is not None  # Minigrid's student reads every state
        out.append(
            Labelled(
                visit=visit,
                features=features,
                mask=domain.student_mask(validated),
                model=hint["action_name"] if hint["available"] else None,
            )
        )
    return out


def train(student: Student, labelled: Sequence[Labelled], batch_size: int) -> list[dict[str, Any]]:
    """Train ``student`` on the model's labels in order; the agreement curve."""
    from hint_server.student import RECENT

    actions = DOMAINS[DOMAIN].actions
    taught = [(s, actions.index(s.model)) for s in labelled if s.model is not None]
    if not taught:
        raise SystemExit("hint-eval: the model gave no valid hint to learn from")
    checkpoint = FIRST_CHECKPOINT
    curve = []
    for start in range(0, len(taught), batch_size):
        chunk = taught[start : start + batch_size]
        student.learn(
            [s.features for s, _ in chunk], [s.mask for s, _ in chunk], [a for _, a in chunk]
        )
        if student.labels >= checkpoint or start + batch_size >= len(taught):
            while checkpoint <= student.labels:
                checkpoint *= 2
            window = min(student.labels, RECENT)
            recent = (student.recent_agreement or 0) * window
            curve.append(
                {
                    "labels": student.labels,
                    "window": window,
                    **rate_columns("recent_agree", recent, window),
                    **rate_columns("agree", student.agreed, student.labels),
                }
            )
    return curve


def source_row(
    name: str, reference: str, answers: Sequence[str | None], truth: Sequence[str | None]
) -> dict[str, Any]:
    """How often ``answers`` (None: no answer) match ``truth`` (None: nothing to match)."""
    pairs = [(a, t) for a, t in zip(answers, truth, strict=True) if t is not None]
    answered = [(a, t) for a, t in pairs if a is not None]
    hits = sum(a == t for a, t in answered)
    return {
        "source": name,
        "against": reference,
        "states": len(pairs),
        "answered": len(answered),
        **rate_columns("coverage", len(answered), len(pairs)),
        **rate_columns("agree_answered", hits, len(answered)),
        **rate_columns("agree_all", hits, len(pairs)),
    }


def heldout(
    client: httpx.Client,
    student: Student,
    states: Sequence[Labelled],
    thresholds: Sequence[float],
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The held-out table (one row per source and reference) and its per-state rows."""
    bot = [s.visit.reference for s in states]
    model = [s.model for s in states]
    replies = student.answer([s.features for s in states], [s.mask for s in states])
    uniform_p = uniform_agreement(client, [s.visit for s in states])
    rows = [source_row("model", "bot", model, bot)]
    for threshold in thresholds:
        confident = [r.action_name if r and r.confidence >= threshold else None for r in replies]
        name = f"student ≥ {threshold:g}"
        rows += [
            source_row(name, "bot", confident, bot),
            source_row(name, "model", confident, model),
        ]
    uniform = sum(uniform_p.values())
    rows.append(
        {
            **source_row("uniform", "bot", bot, bot),
            **rate_columns("agree_answered", uniform, len(states)),
            **rate_columns("agree_all", uniform, len(states)),
        }
    )
    rows.append(source_row("always forward", "bot", ["forward"] * len(bot), bot))
    per_state = [
        {
            "env": s.visit.env_id,
            "seed": s.visit.seed,
            "step": s.visit.step,
            "bot": s.visit.reference,
            "model": s.model or "",
            "student": r.action_name if r else "",
            "student_confidence": round(r.confidence, 4) if r else "",
            "uniform_p": round(uniform_p[s.visit], 6),
        }
        for s, r in zip(states, replies, strict=True)
    ]
    return rows, per_state


def markdown(curve: Sequence[dict[str, Any]], rows: Sequence[dict[str, Any]]) -> str:
    lines = [
        "| labels | student = teacher, last labels | % | 95% CI | all labels % |",
        "|---|---|---|---|---|",
    ]
    for c in curve:
        cells = [c["labels"], c["window"], c["recent_agree_pct"], c["recent_agree_ci"]]
        cells.append(c["agree_pct"])
        lines.append("| " + " | ".join(str(x) for x in cells) + " |")
    lines += [
        "",
        "| source | against | states | coverage % | agree where it answers % | 95% CI "
        "| agree of all % | 95% CI |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        cells = [r["source"], r["against"], r["states"], r["coverage_pct"]]
        cells += [r["agree_answered_pct"], r["agree_answered_ci"]]
        cells += [r["agree_all_pct"], r["agree_all_ci"]]
        lines.append("| " + " | ".join(str(x) for x in cells) + " |")
    return "\n".join(lines)


def evaluate(client: httpx.Client, args: EvalArgs) -> str:
    """hint-eval on Minigrid: the student alone with ``--student-labels``, else the prompt
    variants (``evaluate.run``)."""
    if student_options(args).student_labels:
        return run(client, args)
    return evaluate_variants(client, args)


def student_options(args: EvalArgs) -> MinigridEvalOptions:
    options: MinigridEvalOptions = MINIGRID.options_from(args, MinigridEvalOptions)
    return options


def run(client: httpx.Client, args: EvalArgs) -> str:
    """The student alone: trained on ``--student-labels`` states, tested on
    ``--student-heldout`` others."""
    import torch

    from hint_server.settings import Settings
    from hint_server.student import Student, StudentConfig

    options = one_variant(args)
    asked = student_options(args)
    seen: set[str] = set()
    train_states = draw(args, range(HELDOUT_SEED), asked.student_labels, seen)
    test_states = draw(args, itertools.count(HELDOUT_SEED), asked.student_heldout, seen)
    labelled = label(client, args, train_states, options)
    tested = label(client, args, test_states, options)
    size = labelled[0].features.size
    torch.manual_seed(0)  # the network's first weights: the same run, the same report
    # Confidence 0: every answer comes back with its confidence, cut at each threshold here.
    student = Student("hint-eval", DOMAINS[DOMAIN], size, StudentConfig(min_confidence=0.0))
    curve = train(student, labelled, asked.student_label_batch)
    server_default = Settings.model_fields["student_min_confidence"].default
    rows, per_state = heldout(client, student, tested, (0.0, server_default))

    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(args.out / "student_eval_curve.csv", curve)
    write_csv(args.out / "student_eval.csv", rows)
    write_csv(args.out / "student_eval_states.csv", per_state)
    request = {**train_states[0].request, "options": options}
    validated = DOMAINS[DOMAIN].request_model.model_validate(request)
    model_id = client.post("/v1/prompt", json=request).json()["model_id"]
    table = (
        f"Student of model `{model_id}`, prompt options "
        f"{validated.options.model_dump(mode='json')}; {len(train_states)} label states "
        f"({curve[-1]['labels']} labelled) from seeds below {HELDOUT_SEED}, "
        f"{len(tested)} held-out states from seeds {HELDOUT_SEED}+, on {', '.join(envs_of(args))} "
        f"(at most {args.max_states} states an episode, history {args.history}). "
        "student = teacher: the student's action is the model's, before that label trains it. "
        "Held out: a student answers where its confidence reaches the threshold; agree of all "
        "counts a missing answer as a miss; 95% Wilson intervals.\n\n" + markdown(curve, rows)
    )
    (args.out / "student_eval.md").write_text(table + "\n")
    return table
