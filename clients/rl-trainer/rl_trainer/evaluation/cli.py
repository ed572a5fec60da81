"""``hint-eval``: how good are the server's hints? (the thesis's RQ1)

Rolls out the BabyAI bot on each env with fixed seeds, asks the server for a hint in every
visited state in each (encoding × prompting × abstraction) variant, and compares the hint
with the bot's action. Beside every variant it reports what a hint must beat on the same
states: always the most common bot action, and a uniform choice among the allowed answers.
Writes ``hint_eval.md``, ``hint_eval.csv`` (one row per variant and env) and
``hint_eval_states.csv`` (one row per variant and state, to recompute any figure) under
``--out`` and prints the tables. Without ``--server`` it starts a local hint server.
``--domain tictactoe`` evaluates TicTacToe instead (``rl_trainer.domains.tictactoe.evaluate``),
``--domain dond`` Deal-or-No-Deal on its curated dataset (``rl_trainer.domains.dond.evaluate``).
"""

from __future__ import annotations

import csv
import itertools
import math
import statistics
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import tyro

from hintrl_schemas import DOMAINS, Prompting
from hintrl_schemas.domains.minigrid import ACTIONS
from rl_trainer.core.local_server import local_hint_server, local_server_args
from rl_trainer.domains.base import EnvSettings
from rl_trainer.domains.minigrid import MinigridOptions, Observation, env_factory, hint_request

DEFAULT_ENVS = ("BabyAI-GoToObj-v0", "BabyAI-OpenDoor-v0", "BabyAI-PickupLoc-v0")
Z95 = 1.959963984540054
"""The standard normal's 97.5% quantile, for two-sided 95% intervals."""
BOOTSTRAP_RESAMPLES = 2000
PRIMITIVE = "primitive"
"""The abstraction every domain has: answers that are its actions."""


@dataclass
class EvalArgs:
    """Hint quality against the BabyAI bot, per prompt variant."""

    envs: tuple[str, ...] = DEFAULT_ENVS
    """Minigrid/BabyAI env ids."""
    episodes: int = 2
    """Bot episodes per env, with seeds 0, 1, ... (ignored when --seeds is given)."""
    seeds: tuple[int, ...] | None = None
    """Explicit env seeds, one bot episode each: select a variant on some seeds and report
    it on others."""
    max_states: int = 8
    """States per episode at most (the first ones the bot visits)."""
    observation: Observation = "view"
    """Minigrid: the state each prompt shows, the agent's 7×7 view or the full grid (what
    the thesis's LLM saw); the bot, and so the states and its actions, are the same."""
    history: int = 4
    """Recent actions in each request (the p of the thesis)."""
    encodings: tuple[str, ...] | None = None
    """State encodings to try; unset: every one the domain supports."""
    promptings: tuple[Prompting, ...] = tuple(Prompting)
    abstractions: tuple[str, ...] | None = None
    """Output abstractions to try; unset: every one the domain supports."""
    batch_size: int = 8
    """Requests per POST /v1/hints."""
    deadline_ms: int = 60_000
    """Per hint; generous, since quality is measured here, not speed."""
    timeout_retries: int = 5
    """Times a hint that timed out is asked for again (its computation fills the cache)."""
    server: str | None = None
    """Base URL of a hint server; unset starts a local one."""
    backend: str | None = None
    """The local server's backend (mock, transformers, ...); unset: its default, the
    embedded model."""
    adapter: Path | None = None
    """The local server's LoRA adapter (``hint-tune train``'s folder), served merged."""
    out: Path = Path("runs/hint-eval")
    domain: str = "minigrid"
    """minigrid (against the BabyAI bot on --envs), tictactoe (against minimax and a
    trained DQN, in games against --opponents) or dond (against the expert on the dataset)."""
    opponents: tuple[str, ...] = ("random", "heuristic")
    """TicTacToe: the opponents whose games give the states, one game per seed each."""
    available_actions: tuple[bool, ...] = (True, False)
    """TicTacToe: list the legal moves in the prompt, or not (then occupied cells can be
    answered: Table 5.8's invalid moves)."""
    dqn_path: Path | None = None
    """TicTacToe: a saved masked DQN (``GreedyPolicy.save``) as the second reference; unset:
    train one and save it as ``--out``/dqn.pt."""
    dqn_frames: int = 20_000
    """TicTacToe: frames of training against the random opponent when no --dqn-path."""
    dqn_seed: int = 0
    dond_dataset: Path | None = None
    """DoND: a file written by dond-dataset; unset: its 100 default contexts, built here."""
    dond_contexts: int | None = None
    """DoND: only the first N contexts (a slow model's partial run)."""

    def env_seeds(self) -> tuple[int, ...]:
        return self.seeds if self.seeds is not None else tuple(range(self.episodes))

    def variants(self, domain: str) -> list[tuple[str, str, str]]:
        """(encoding, prompting, abstraction) for every variant asked for, checked against
        what the domain supports so a typo fails before any model time is spent."""
        spec = DOMAINS[domain]
        encodings = self.encodings or spec.encodings
        abstractions = self.abstractions or spec.abstractions
        for asked, supported, what in (
            (encodings, spec.encodings, "encoding"),
            (abstractions, spec.abstractions, "abstraction"),
        ):
            unknown = sorted(set(asked) - set(supported))
            if unknown:
                raise SystemExit(f"{domain} has no {what} {unknown}; it has {list(supported)}")
        promptings = [p.value for p in self.promptings]
        return list(itertools.product(encodings, promptings, abstractions))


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

    @property
    def name(self) -> str:
        return f"{self.encoding}/{self.prompting}/{self.abstraction}"


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (Wilson 1927).

    Unlike the normal approximation it stays inside [0, 1] and is not degenerate at 0 or n
    successes, which matters for the small state sets evaluated here.

    >>> [round(x, 4) for x in wilson_interval(8, 10)]
    [0.4902, 0.9433]
    """
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denominator = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    return (max(0.0, centre - half), min(1.0, centre + half))


def rate_columns(key: str, hits: float, n: int) -> dict[str, Any]:
    """A rate of ``hits`` in ``n`` as a table's two columns: ``<key>_pct`` and its 95%
    Wilson interval ``<key>_ci`` (whole percents, "low–high").

    >>> rate_columns("exact", 8, 10)
    {'exact_pct': 80.0, 'exact_ci': '49–94'}
    """
    low, high = wilson_interval(round(hits), n)
    return {
        f"{key}_pct": round(100 * hits / n, 1),
        f"{key}_ci": f"{100 * low:.0f}–{100 * high:.0f}",
    }


def median_latency(latency_ms: Sequence[float]) -> float | str:
    """The median latency in ms to a tenth, or "" (an empty cell) when nothing was timed."""
    return round(statistics.median(latency_ms), 1) if latency_ms else ""


def bootstrap_interval(
    differences: Sequence[float], *, resamples: int = BOOTSTRAP_RESAMPLES, seed: int = 0
) -> tuple[float, float]:
    """A 95% percentile-bootstrap interval of a mean over states (paired differences).

    The margin of a variant over a baseline is a mean of per-state differences on the same
    states, so resampling states keeps the pairing; a fixed seed makes reports repeatable.
    """
    values = np.asarray(differences, dtype=float)
    if values.size == 0:
        return (0.0, 0.0)
    rng = np.random.default_rng(seed)
    means = rng.choice(values, size=(resamples, values.size), replace=True).mean(axis=1)
    low, high = np.quantile(means, [0.025, 0.975])
    return (float(low), float(high))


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
    options = MinigridOptions(observation=observation)
    env = env_factory(EnvSettings(env_id, oracle=True, options=options))
    visits = []
    for seed in seeds:
        obs, info = env.reset(seed=seed)
        past: list[str] = []
        for step in range(max_states):
            action = info["oracle_action"]
            if action is None:  # the bot gave up: there is nothing to compare with
                break
            request = hint_request(obs, info["mission"], history=past[len(past) - history :])
            visits.append(Visit(env_id, seed, step, request, ACTIONS[action]))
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


def ask(
    client: httpx.Client, requests: Sequence[dict[str, Any]], *, retries: int
) -> list[dict[str, Any]]:
    """The hints for ``requests`` (``POST /v1/hints``), asking again for those that timed out.

    A timed-out computation still finishes and fills the server's cache, so asking again
    gets the model's own answer: a slow machine must not count as a wrong hint. A hint's
    ``latency_ms`` is then the sum over its attempts.
    """
    response = client.post("/v1/hints", json={"requests": list(requests)})
    response.raise_for_status()
    hints: list[dict[str, Any]] = response.json()["hints"]
    late = [i for i, h in enumerate(hints) if h.get("reason") == "timeout"]
    if late and retries > 0:
        again = ask(client, [requests[i] for i in late], retries=retries - 1)
        for i, hint in zip(late, again, strict=True):
            hints[i] = {**hint, "latency_ms": hints[i]["latency_ms"] + hint["latency_ms"]}
    return hints


def evaluate(client: httpx.Client, args: EvalArgs, visits: Sequence[Visit]) -> list[VariantResult]:
    results = []
    domain = visits[0].request["domain"]
    for encoding, prompting, abstraction in args.variants(domain):
        result = VariantResult(encoding, prompting, abstraction)
        results.append(result)
        options = {"encoding": encoding, "prompting": prompting, "abstraction": abstraction}
        for start in range(0, len(visits), args.batch_size):
            chunk = visits[start : start + args.batch_size]
            requests = [
                {**v.request, "options": options, "deadline_ms": args.deadline_ms} for v in chunk
            ]
            hints = ask(client, requests, retries=args.timeout_retries)
            for visit, request, hint in zip(chunk, requests, hints, strict=True):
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
            "encoding": r.encoding,
            "prompting": r.prompting,
            "abstraction": r.abstraction,
            "env": a.visit.env_id,
            "seed": a.visit.seed,
            "step": a.visit.step,
            "reference": a.visit.reference,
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


def _ci(row: dict[str, Any], key: str) -> str:
    return f"{row[key + '_low_pct']}–{row[key + '_high_pct']}"


def markdown(rows: Sequence[dict[str, Any]]) -> str:
    """The variants over all states, best agreement first, then each env."""
    head = ["encoding", "prompting", "abstraction", "states", "agree %", "95% CI"]
    head += ["best baseline", "margin", "margin 95% CI", "top actions", "valid %"]
    head += ["latency p50 ms", "prompt tokens"]
    overall = sorted((r for r in rows if r["env"] == "all"), key=lambda r: -r["agree_pct"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in overall:
        cells = [r["encoding"], r["prompting"], r["abstraction"], r["states"], r["agree_pct"]]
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
        head = ["env", "encoding", "prompting", "abstraction", "states", "agree %", "95% CI"]
        head += ["majority", "uniform %", "margin"]
        lines += ["", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for r in per_env:
            cells = [r["env"], r["encoding"], r["prompting"], r["abstraction"], r["states"]]
            cells += [r["agree_pct"], _ci(r, "agree")]
            cells += [f"{r['majority_action']} {r['majority_pct']}%", r["uniform_pct"]]
            cells += [f"{r['margin_pct']:+}"]
            lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(lines)


def _baseline_cell(row: dict[str, Any]) -> str:
    best = max(row["majority_pct"], row["uniform_pct"])
    return f"{row['best_baseline']} {best}%"


def write_csv(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def run(args: EvalArgs) -> str:
    runners = {"minigrid": _run_minigrid, "tictactoe": _run_tictactoe, "dond": _run_dond}
    if args.domain not in runners:
        raise SystemExit(f"hint-eval knows {sorted(runners)}, not {args.domain!r}")
    return _at_server(args, runners[args.domain])


def _run_minigrid(client: httpx.Client, args: EvalArgs) -> str:
    seeds = args.env_seeds()
    visits = [
        v
        for env_id in args.envs
        for v in bot_visits(env_id, seeds, args.max_states, args.history, args.observation)
    ]
    return evaluate_and_write(client, args, visits)


def _run_tictactoe(client: httpx.Client, args: EvalArgs) -> str:
    from rl_trainer.domains.tictactoe.evaluate import run_tictactoe

    return run_tictactoe(client, args)


def _run_dond(client: httpx.Client, args: EvalArgs) -> str:
    from rl_trainer.domains.dond.evaluate import run_dond

    return run_dond(client, args)


def _at_server(args: EvalArgs, work: Callable[[httpx.Client, EvalArgs], str]) -> str:
    """``work`` with a client of ``--server``, or of a local server started for it."""
    timeout = args.deadline_ms / 1000 + 30
    if args.server is not None:
        with httpx.Client(base_url=args.server, timeout=timeout) as client:
            return work(client, args)
    with (
        local_hint_server(local_server_args(args.backend, adapter=args.adapter)) as url,
        httpx.Client(base_url=url, timeout=timeout) as client,
    ):
        return work(client, args)


def evaluate_and_write(client: httpx.Client, args: EvalArgs, visits: Sequence[Visit]) -> str:
    """Every variant on ``visits``: the tables returned, the files written under ``--out``."""
    uniform_p = uniform_agreement(client, visits)
    results = evaluate(client, args, visits)
    model_id = client.post("/v1/prompt", json=visits[0].request).json()["model_id"]
    rows = summary_rows(results, uniform_p)
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(args.out / "hint_eval.csv", rows)
    write_csv(args.out / "hint_eval_states.csv", state_rows(results, uniform_p))
    envs = ", ".join(args.envs)
    seeds = ", ".join(map(str, args.env_seeds()))
    table = (
        f"Model `{model_id}`; {len(visits)} bot states from {envs} "
        f"(seeds {seeds}, at most {args.max_states} states each, history {args.history}; "
        f"the prompt shows the {'full grid' if args.observation == 'full' else '7×7 view'}). "
        "agree: the hint is the bot's action (of all states), with a 95% Wilson interval; "
        "margin: agree less the best trivial baseline, with a 95% paired bootstrap interval.\n\n"
        + markdown(rows)
    )
    (args.out / "hint_eval.md").write_text(table + "\n")
    return table


def main() -> None:
    print(run(tyro.cli(EvalArgs)))
