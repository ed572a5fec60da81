"""``hint-eval`` on Minigrid: how good are the server's hints? (the thesis's RQ1)

Rolls out the BabyAI bot on each env with fixed seeds, asks the server for a hint in every
visited state in each (observation × encoding × prompting × abstraction) variant, and
compares the hint with the bot's action. The observation is what the prompt shows of the
same state: the agent's view, or the full grid. Beside every variant it reports what a
hint must beat on the same states: always the most common bot action, and a uniform choice
among the allowed answers.
Writes ``hint_eval.md``, ``hint_eval.csv`` (one row per variant and env) and
``hint_eval_states.csv`` (one row per variant and state, to recompute any figure) under
``--out`` and returns the tables.
"""

from __future__ import annotations

import itertools
import statistics
from collections import Counter
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import httpx

from hintrl_schemas.domains.minigrid import (
    ACTIONS,
    MinigridHintRequest,
    is_full_grid,
    parse_mission,
    visible_objects,
)
from rl_trainer.domains.base import EnvSettings
from rl_trainer.domains.minigrid import (
    DOMAIN,
    HINT_GRID,
    MinigridEvalOptions,
    MinigridOptions,
    Observation,
    env_factory,
    hint_request,
)
from rl_trainer.evaluation.core import (
    PRIMITIVE,
    ask,
    bootstrap_interval,
    wilson_interval,
    write_csv,
)

if TYPE_CHECKING:
    from rl_trainer.evaluation.cli import EvalArgs

DEFAULT_ENVS = ("BabyAI-GoToObj-v0", "BabyAI-OpenDoor-v0", "BabyAI-PickupLoc-v0")


@dataclass(frozen=True, eq=False)
class Visit:
    """One state the reference policy visited, and what it did there.

    Compared and hashed by identity (its request is a dict): figures are keyed by visit.
    """

    env_id: str
    seed: int
    step: int
    request: dict[str, Any]
    reference: str
    """The reference policy's action (the BabyAI bot's), by name."""
    shown: Mapping[Observation, dict[str, Any]] = field(default_factory=dict)
    """The same state's request as each observation shows it (``request`` is one of them)."""

    def request_as(self, observation: Observation) -> dict[str, Any]:
        return self.shown.get(observation, self.request)


@dataclass(frozen=True)
class Answer:
    """One variant's hint for one visit."""

    visit: Visit
    available: bool
    action: str | None
    reason: str | None
    latency_ms: float
    prompt_tokens: int | None

    @property
    def agrees(self) -> bool:
        return self.available and self.action == self.visit.reference


@dataclass
class VariantResult:
    encoding: str
    prompting: str
    abstraction: str
    answers: list[Answer] = field(default_factory=list)
    observation: Observation = "view"

    @property
    def name(self) -> str:
        return f"{self.observation}/{self.encoding}/{self.prompting}/{self.abstraction}"


@dataclass(frozen=True)
class Baselines:
    """The trivial hints on a set of states: what any variant must beat."""

    majority_action: str
    majority: float
    """Agreement of always answering the most common reference action on these states."""
    uniform: float
    """Expected agreement of a uniform choice among each state's allowed answers (exact)."""

    @property
    def best(self) -> float:
        return max(self.majority, self.uniform)

    @property
    def best_name(self) -> str:
        return f"always {self.majority_action}" if self.majority >= self.uniform else "uniform"


def baselines(visits: Sequence[Visit], uniform_p: dict[Visit, float]) -> Baselines:
    """``uniform_p`` maps a visit to the chance that a uniform allowed answer is its
    reference action."""
    counts = Counter(v.reference for v in visits)
    action, count = counts.most_common(1)[0]
    return Baselines(
        majority_action=action,
        majority=count / len(visits),
        uniform=statistics.fmean(uniform_p[v] for v in visits),
    )


def baseline_hits(
    visits: Sequence[Visit], base: Baselines, uniform_p: dict[Visit, float]
) -> list[float]:
    """Per-state agreement of the best trivial baseline (1/0 for a constant, p for uniform)."""
    if base.majority >= base.uniform:
        return [float(v.reference == base.majority_action) for v in visits]
    return [uniform_p[v] for v in visits]


def bot_visits(
    env_id: str,
    seeds: Iterable[int],
    max_states: int,
    history: int,
    observation: Observation = "view",
) -> list[Visit]:
    # The view and, beside it, the full grid of the same state (--hint-view full's env).
    options = MinigridOptions(hint_view="full")
    env = env_factory(EnvSettings(env_id, oracle=True, options=options))
    visits = []
    for seed in seeds:
        obs, info = env.reset(seed=seed)
        past: list[str] = []
        for step in range(max_states):
            action = info["oracle_action"]
            if action is None:  # the bot gave up: there is nothing to compare with
                break
            # From max(0, ...): a negative start would keep too few ([-1:] of 3 for 4), and
            # [-0:] would keep all of it.
            recent = past[max(0, len(past) - history) :]
            view = {key: value for key, value in obs.items() if key != HINT_GRID}
            shown: dict[Observation, dict[str, Any]] = {
                "view": hint_request(view, info["mission"], history=recent),
                "full": hint_request(obs, info["mission"], history=recent),
            }
            visits.append(Visit(env_id, seed, step, shown[observation], ACTIONS[action], shown))
            past.append(ACTIONS[action])
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
    env.close()
    return visits


def uniform_agreement(client: httpx.Client, visits: Sequence[Visit]) -> dict[Visit, float]:
    """For each state, the chance that a uniform pick among its allowed primitive answers
    is the reference action, from the server's own list (``POST /v1/prompt``).

    Primitive answers, not the variant's: a subgoal's mapping to an action lives in the
    server, and the baseline must be the same for every variant it is compared with.
    """
    out = {}
    for visit in visits:
        body = {**visit.request, "options": {"abstraction": PRIMITIVE}}
        response = client.post("/v1/prompt", json=body)
        response.raise_for_status()
        allowed = response.json()["allowed_answers"]
        out[visit] = (visit.reference in allowed) / len(allowed)
    return out


def hints_in_batches(
    client: httpx.Client,
    args: EvalArgs,
    visits: Sequence[Visit],
    options: dict[str, str],
    observation: Observation | None = None,
) -> Iterator[tuple[Visit, dict[str, Any], dict[str, Any]]]:
    """Each visit, its request in ``options`` (as ``observation`` shows it; None: the
    visit's own request) and the server's hint for it, asked ``--batch-size`` at a time."""
    for start in range(0, len(visits), args.batch_size):
        chunk = visits[start : start + args.batch_size]
        requests = [
            {
                **(v.request if observation is None else v.request_as(observation)),
                "options": options,
                "deadline_ms": args.deadline_ms,
            }
            for v in chunk
        ]
        hints = ask(client, requests, retries=args.timeout_retries)
        yield from zip(chunk, requests, hints, strict=True)


def evaluate(client: httpx.Client, args: EvalArgs, visits: Sequence[Visit]) -> list[VariantResult]:
    results = []
    domain = visits[0].request["domain"]
    variants = itertools.product(observations_of(args), args.variants(domain))
    for observation, (encoding, prompting, abstraction) in variants:
        result = VariantResult(encoding, prompting, abstraction, observation=observation)
        results.append(result)
        options = {"encoding": encoding, "prompting": prompting, "abstraction": abstraction}
        batches = hints_in_batches(client, args, visits, options, observation)
        for visit, request, hint in batches:
            prompt = client.post("/v1/prompt", json=request).json()
            result.answers.append(
                Answer(
                    visit=visit,
                    available=hint["available"],
                    action=hint["action_name"] if hint["available"] else None,
                    reason=hint.get("reason"),
                    latency_ms=hint["latency_ms"],
                    prompt_tokens=prompt.get("prompt_tokens"),
                )
            )
    return results


def summary_row(
    result: VariantResult, group: str, answers: Sequence[Answer], uniform_p: dict[Visit, float]
) -> dict[str, Any]:
    """One variant on one group of states (an env, or ``all``), with its baselines."""
    visits = [a.visit for a in answers]
    base = baselines(visits, uniform_p)
    n = len(answers)
    agree = sum(a.agrees for a in answers)
    low, high = wilson_interval(agree, n)
    hits = baseline_hits(visits, base, uniform_p)
    margin_low, margin_high = bootstrap_interval(
        [a.agrees - h for a, h in zip(answers, hits, strict=True)]
    )
    valid = [a for a in answers if a.available]
    actions = Counter(a.action for a in valid)
    reasons = Counter(a.reason for a in answers if not a.available)
    tokens = [a.prompt_tokens for a in answers if a.prompt_tokens is not None]
    return {
        "observation": result.observation,
        "encoding": result.encoding,
        "prompting": result.prompting,
        "abstraction": result.abstraction,
        "env": group,
        "states": n,
        "valid_pct": _pct(len(valid) / n),
        "agree_pct": _pct(agree / n),
        "agree_low_pct": _pct(low),
        "agree_high_pct": _pct(high),
        "majority_action": base.majority_action,
        "majority_pct": _pct(base.majority),
        "uniform_pct": _pct(base.uniform),
        "best_baseline": base.best_name,
        "margin_pct": _pct(agree / n - base.best),
        "margin_low_pct": _pct(margin_low),
        "margin_high_pct": _pct(margin_high),
        "top_actions": ", ".join(f"{a} {c / len(valid):.0%}" for a, c in actions.most_common(3)),
        "unavailable": ", ".join(f"{k} {v}" for k, v in reasons.most_common()),
        "latency_ms_p50": round(statistics.median(a.latency_ms for a in answers), 1),
        "prompt_tokens": round(statistics.mean(tokens)) if tokens else "",
    }


def _pct(x: float) -> float:
    return round(100 * x, 1)


def summary_rows(
    results: Sequence[VariantResult], uniform_p: dict[Visit, float]
) -> list[dict[str, Any]]:
    """Per variant: one row per env, then one over all states."""
    rows = []
    for result in results:
        envs = dict.fromkeys(a.visit.env_id for a in result.answers)
        for env_id in envs:
            answers = [a for a in result.answers if a.visit.env_id == env_id]
            rows.append(summary_row(result, env_id, answers, uniform_p))
        rows.append(summary_row(result, "all", result.answers, uniform_p))
    return rows


def state_rows(
    results: Sequence[VariantResult], uniform_p: dict[Visit, float]
) -> list[dict[str, Any]]:
    return [
        {
            "observation": r.observation,
            "encoding": r.encoding,
            "prompting": r.prompting,
            "abstraction": r.abstraction,
            "env": a.visit.env_id,
            "seed": a.visit.seed,
            "step": a.visit.step,
            "reference": a.visit.reference,
            "target_in_view": _flag(target_in_view(a.visit)),
            "hint": a.action or "",
            "available": int(a.available),
            "reason": a.reason or "",
            "agree": int(a.agrees),
            "uniform_p": round(uniform_p[a.visit], 6),
            "latency_ms": a.latency_ms,
        }
        for r in results
        for a in r.answers
    ]


def _flag(value: bool | None) -> int | str:
    return "" if value is None else int(value)


def _ci(row: dict[str, Any], key: str) -> str:
    return f"{row[key + '_low_pct']}–{row[key + '_high_pct']}"


def markdown(rows: Sequence[dict[str, Any]]) -> str:
    """The variants over all states, best agreement first, then each env."""
    head = ["observation", "encoding", "prompting", "abstraction", "states", "agree %", "95% CI"]
    head += ["best baseline", "margin", "margin 95% CI", "top actions", "valid %"]
    head += ["latency p50 ms", "prompt tokens"]
    overall = sorted((r for r in rows if r["env"] == "all"), key=lambda r: -r["agree_pct"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in overall:
        cells = [r["observation"], r["encoding"], r["prompting"], r["abstraction"], r["states"]]
        cells += [r["agree_pct"]]
        cells += [_ci(r, "agree"), _baseline_cell(r), f"{r['margin_pct']:+}", _ci(r, "margin")]
        cells += [r["top_actions"], r["valid_pct"], r["latency_ms_p50"], r["prompt_tokens"]]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    if overall:
        r = overall[0]
        lines += [
            "",
            f"Trivial baselines on all {r['states']} states: always `{r['majority_action']}` "
            f"{r['majority_pct']}%, uniform over the allowed answers {r['uniform_pct']}%.",
        ]
    per_env = [r for r in rows if r["env"] != "all"]
    if per_env:
        head = ["env", "observation", "encoding", "prompting", "abstraction", "states"]
        head += ["agree %", "95% CI", "majority", "uniform %", "margin"]
        lines += ["", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for r in per_env:
            cells = [r["env"], r["observation"], r["encoding"], r["prompting"], r["abstraction"]]
            cells += [r["states"]]
            cells += [r["agree_pct"], _ci(r, "agree")]
            cells += [f"{r['majority_action']} {r['majority_pct']}%", r["uniform_pct"]]
            cells += [f"{r['margin_pct']:+}"]
            lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(lines)


_SHOWS: dict[Observation, str] = {"view": "the 7×7 view", "full": "the full grid"}


def target_in_view(visit: Visit) -> bool | None:
    """Whether the mission's target is in the agent's 7×7 view of this state; None where the
    mission names no target or the visit has no view. Where it is not, only a hinter that
    reads more than the view can know where to go."""
    request = visit.shown.get("view") if visit.shown else visit.request
    if not request or "state" not in request:
        return None
    parsed = MinigridHintRequest.model_validate(request)
    target = parse_mission(parsed.goal)
    if target is None or is_full_grid(parsed.state):
        return None
    return any(
        o.kind == target.kind and target.color in (None, o.color)
        for o in visible_objects(parsed.state)
    )


def contrasts(results: Sequence[VariantResult]) -> str:
    """Each prompt variant asked in more than one observation: the agreement of each later
    observation less the first's, per env and over all, and on the states whose target the
    view hides, with a 95% paired bootstrap interval over states (both saw the same states:
    the evidence a choice rests on)."""
    by_variant: dict[tuple[str, str, str], list[VariantResult]] = {}
    for r in results:
        by_variant.setdefault((r.encoding, r.prompting, r.abstraction), []).append(r)
    head = ["states of", "encoding/prompting/abstraction", "observations", "states"]
    head += ["agree %", "difference", "95% CI", "only the later right", "only the first"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for variant, shown in by_variant.items():
        first = shown[0]
        hidden = {id(a.visit) for a in first.answers if target_in_view(a.visit) is False}
        for later in shown[1:]:
            pairs = list(zip(first.answers, later.answers, strict=True))
            for label, mine in _paired_groups(pairs, hidden):
                cells = [label, "/".join(variant), f"{first.observation} → {later.observation}"]
                lines.append("| " + " | ".join(cells + _paired_cells(mine)) + " |")
    return "\n".join(lines) if len(lines) > 2 else ""


def _paired_groups(
    pairs: Sequence[tuple[Answer, Answer]], hidden: set[int]
) -> Iterator[tuple[str, list[tuple[Answer, Answer]]]]:
    """Each env and all states, each followed by its states whose target is out of view."""
    for env in [*dict.fromkeys(a.visit.env_id for a, _ in pairs), "all"]:
        mine = [(a, b) for a, b in pairs if env in ("all", a.visit.env_id)]
        yield env, mine
        out_of_view = [(a, b) for a, b in mine if id(a.visit) in hidden]
        if out_of_view:
            yield f"{env}, target out of view", out_of_view


def _paired_cells(pairs: Sequence[tuple[Answer, Answer]]) -> list[str]:
    differences = [float(b.agrees) - float(a.agrees) for a, b in pairs]
    low, high = bootstrap_interval(differences)
    before = _pct(statistics.fmean(a.agrees for a, _ in pairs))
    after = _pct(statistics.fmean(b.agrees for _, b in pairs))
    gained, lost = sum(d > 0 for d in differences), sum(d < 0 for d in differences)
    return [
        str(len(pairs)),
        f"{before} → {after}",
        f"{_pct(statistics.fmean(differences)):+}",
        f"{_pct(low)}–{_pct(high)}",
        str(gained),
        str(lost),
    ]


def _baseline_cell(row: dict[str, Any]) -> str:
    best = max(row["majority_pct"], row["uniform_pct"])
    return f"{row['best_baseline']} {best}%"


def run(client: httpx.Client, args: EvalArgs) -> str:
    """hint-eval on Minigrid: the bot's states on ``--envs`` (unset: ``DEFAULT_ENVS``)."""
    seeds = args.env_seeds()
    visits = [
        v
        for env_id in envs_of(args)
        for v in bot_visits(env_id, seeds, args.max_states, args.history, observation_of(args))
    ]
    return evaluate_and_write(client, args, visits)


def envs_of(args: EvalArgs) -> tuple[str, ...]:
    return args.envs or DEFAULT_ENVS


def observations_of(args: EvalArgs) -> tuple[Observation, ...]:
    """``--observation``'s values, each once, in order."""
    options: MinigridEvalOptions = DOMAIN.options_from(args, MinigridEvalOptions)
    return tuple(dict.fromkeys(options.observation)) or ("view",)


def observation_of(args: EvalArgs) -> Observation:
    """The first ``--observation``: the one a visit's own request shows."""
    return observations_of(args)[0]


def evaluate_and_write(client: httpx.Client, args: EvalArgs, visits: Sequence[Visit]) -> str:
    """Every variant on ``visits``: the tables returned, the files written under ``--out``."""
    uniform_p = uniform_agreement(client, visits)
    results = evaluate(client, args, visits)
    model_id = client.post("/v1/prompt", json=visits[0].request).json()["model_id"]
    rows = summary_rows(results, uniform_p)
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(args.out / "hint_eval.csv", rows)
    write_csv(args.out / "hint_eval_states.csv", state_rows(results, uniform_p))
    envs = ", ".join(envs_of(args))
    shows = " or ".join(_SHOWS[o] for o in observations_of(args))
    seeds = ", ".join(map(str, args.env_seeds()))
    table = (
        f"Model `{model_id}`; {len(visits)} bot states from {envs} "
        f"(seeds {seeds}, at most {args.max_states} states each, history {args.history}; "
        f"the prompt shows {shows}). "
        "agree: the hint is the bot's action (of all states), with a 95% Wilson interval; "
        "margin: agree less the best trivial baseline, with a 95% paired bootstrap interval.\n\n"
        + markdown(rows)
    )
    paired = contrasts(results)
    if paired:
        table += "\n\nThe same states in each observation, paired:\n\n" + paired
    (args.out / "hint_eval.md").write_text(table + "\n")
    return table
