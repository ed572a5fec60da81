"""What ``rl-trainer train`` prints when a run ends: a short table a person reads, then one
sentence when most hints were not shown, saying why and what to do.

The figures are summary.json's (which stays as it is, and ``--json`` prints), with the run's
wall time, the hint client's counts and the local server's warm-up batch beside them.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from rich.console import Console
from rich.table import Table

from rl_trainer.core.client import ClientStats
from rl_trainer.core.warm_up import DEFAULT_DEADLINE_MS
from rl_trainer.reporting.student import agreement

if TYPE_CHECKING:
    from rl_trainer.running.run import RunResult

MOSTLY_UNAVAILABLE = 0.5
"""Below this share of the hints asked shown, the summary says why the others were not."""


def _duration(seconds: float) -> str:
    minutes, s = divmod(round(seconds), 60)
    return f"{minutes} min {s} s" if minutes else f"{seconds:.1f} s"


def _count(n: float | None) -> str:
    return "-" if n is None else f"{n:,.0f}"


def summary_table(result: RunResult) -> Table:
    summary = result.summary
    title = f"{summary['method']} on {summary['env']}, seed {summary['seed']}"
    table = Table(title=title, show_header=False)
    table.add_column(style="bold")
    table.add_column()
    frames = int(summary["frames"])
    wall = result.wall_s
    rate = f" ({frames / wall:,.0f} frames/s)" if wall else ""
    table.add_row("frames", f"{frames:,}")
    table.add_row("wall time", (_duration(wall) if wall else "-") + rate)
    final = summary.get("final_success")
    episodes = int(summary["episodes"])
    window = f" (rolling, last {min(int(summary['window']), episodes):,} of {episodes:,} episodes)"
    table.add_row("success", ("-" if final is None else f"{100 * final:.1f}%") + window)
    thresholds = summary.get("frames_to_success") or {}
    reached = ", ".join(f"{t}%: {_count(f)}" for t, f in thresholds.items())
    table.add_row("frames to success", reached or "-")
    ledger = summary.get("ledger")
    if ledger is not None:
        asked = int(ledger["hints"])
        neutral = int(ledger["answers"]["neutral"])
        shown = asked - neutral
        share = f" ({100 * shown / asked:.1f}%)" if asked else ""
        table.add_row("hints asked", f"{asked:,} in {ledger['calls']:,} calls")
        table.add_row("hints shown", f"{shown:,}{share}")
        reasons = ledger["neutral_by_reason"]
        table.add_row(
            "neutral, by reason",
            ", ".join(f"{r}: {n:,}" for r, n in reasons.items()) or "none",
        )
    quality = summary.get("hint_quality")
    if quality is not None:
        best = quality["best_constant"]
        table.add_row(
            "hint quality",
            f"{100 * quality['matched_oracle']:.1f}% of {quality['shown']:,} compared matched "
            f"the oracle; always {best['action']!r}: {100 * best['share']:.1f}%",
        )
    if result.client is not None and ledger is not None:
        stats = result.client
        answers = ledger["answers"]
        table.add_row(
            "model calls",
            f"{stats.sent:,} sent, {answers['model']:,} hints computed by the model",
        )
        if answers.get("student"):
            agreed = agreement(summary)
            said = "" if agreed is None else f" (it agreed with the model on {100 * agreed:.1f}%)"
            table.add_row("student", f"{answers['student']:,} hints answered{said}")
        table.add_row(
            "cache hits",
            f"{answers['server_cache']:,} server cache, {answers['near']:,} near cache "
            f"({stats.late_answers:,} late answers kept)",
        )
    if result.warm_up is not None:
        how = "given" if result.warm_up.given else "from the warm-up batch"
        table.add_row("deadline", f"{result.warm_up.deadline_ms:,} ms ({how})")
    return table


def _round_up_ms(ms: float) -> int:
    return int(math.ceil(ms / 1000) * 1000)


def availability_sentence(result: RunResult) -> str | None:
    """Why most hints were not shown and what to do; None when most were shown."""
    ledger = result.summary.get("ledger")
    if ledger is None or not ledger["hints"]:
        return None
    asked = int(ledger["hints"])
    reasons: Mapping[str, int] = ledger["neutral_by_reason"]
    shown = asked - sum(reasons.values())
    if shown >= MOSTLY_UNAVAILABLE * asked:
        return None
    head = f"{shown:,} of {asked:,} hints were shown"
    stats = result.client
    if stats is None:  # a local source: the oracle had no answer
        causes = ", ".join(f"{r} {n:,} times" for r, n in reasons.items())
        return f"{head}: the hint source gave none ({causes})."
    return f"{head}: {_server_cause(result, stats, reasons)}"


_NOT_REFUSALS = ("timeout", "breaker_open", "late_call", "bad_body")


def _server_cause(result: RunResult, stats: ClientStats, reasons: Mapping[str, int]) -> str:
    # The most common reason is the cause: a student still learning answers few.
    unsure = reasons.get("unsure", 0)
    config = _config(result)
    gate = config.get("min_confidence")
    if unsure and unsure == max(reasons.values()) and gate:
        return (
            f"{unsure:,} hints were held back as unsure (their confidence below "
            f"--min-confidence {gate}, or the student's own), as asked; a lower "
            "--min-confidence shows more (hint-eval --states draws what each threshold keeps)."
        )
    if unsure and unsure == max(reasons.values()) and not config.get("student"):
        return (
            f"{unsure:,} hints were held back as unsure by the server (its own confidence "
            "gate, HINT_MIN_CONFIDENCE, or its student's); this trainer asked for no gate."
        )
    if unsure and unsure == max(reasons.values()):
        return (
            f"the server's student was unsure {unsure:,} times (its confidence below the "
            "server's --student-min-confidence); the model labels those states in the "
            "background, so the student answers more as it learns: a longer run or a lower "
            "--student-min-confidence shows more."
        )
    config = _config(result)
    deadline_ms = int(config.get("deadline_ms") or DEFAULT_DEADLINE_MS)
    late = reasons.get("timeout", 0)
    rested = stats.rested_hints
    slow_calls = stats.failures.get("timeout", 0) + stats.late_calls
    refusals = {
        f: n
        for f, n in stats.failures.items()
        if f not in _NOT_REFUSALS and not f.startswith("http_4")
    }
    if late and slow_calls >= sum(refusals.values()):
        cause = f"the server missed the {deadline_ms / 1000:g} s deadline {late:,} times"
        if rested:
            cause += f" and was rested for the other {rested:,}"
        rate = _hints_per_s(result, stats)
        wanted = 2.0 * deadline_ms
        if rate is not None:
            cause += f"; the model answers about {rate:.1f} hints/s here"
            wanted = max(wanted, 3000 * int(config.get("n_envs") or 8) / rate)
        wanted_ms = min(60_000, _round_up_ms(wanted))
        return f"{cause}, so try --deadline-ms {wanted_ms} or a GPU server (--server URL)."
    if refusals:
        failures = ", ".join(f"{f} {n:,} times" for f, n in refusals.items())
        rest = f" and was rested for the other {rested:,} hints" if rested else ""
        return (
            f"the server could not be reached or failed ({failures}){rest}; check that it "
            "runs and that --server names it (its log says why it failed)."
        )
    causes = ", ".join(f"{r} {n:,} times" for r, n in reasons.items())
    return (
        f"the server answered without a usable hint ({causes}); its log says why, and another "
        "--encoding, --prompting or --abstraction may suit the model better."
    )


def _config(result: RunResult) -> dict[str, Any]:
    """The run's config.json (its settings as the run used them)."""
    try:
        config = json.loads((result.run_dir / "config.json").read_text())
    except (OSError, ValueError):
        return {}
    return config if isinstance(config, dict) else {}


def _hints_per_s(result: RunResult, stats: ClientStats) -> float | None:
    """The model's speed: from the warm-up batch, else from the server's reported time."""
    if result.warm_up is not None and result.warm_up.latency_s > 0:
        return result.warm_up.hints_per_s
    seconds = stats.usage.get("model_ms", 0.0) / 1000
    computed = sum(stats.models.values())
    return computed / seconds if seconds > 0 and computed else None


def print_summary(result: RunResult, console: Console | None = None) -> None:
    console = console or Console()
    console.print(summary_table(result))
    sentence = availability_sentence(result)
    if sentence is not None:
        console.print(sentence, highlight=False)
