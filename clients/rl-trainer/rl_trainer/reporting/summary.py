"""A finished run's ``summary.json``: its settings, its episodes' figures, its hint source's
and hint client's counts, its evaluation and its ledger."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rl_trainer.algos.hint_use import hint_modules
from rl_trainer.core.client import ClientStats
from rl_trainer.core.hint_sources import HintProvider, ServerHints
from rl_trainer.core.ledger import ledger
from rl_trainer.core.schedule import HintSchedule
from rl_trainer.resolution import domain_of
from rl_trainer.running import threads
from rl_trainer.running.runlog import EpisodeLog, summarize
from rl_trainer.running.settings import has_opponent, opponent_of
from rl_trainer.train import TrainArgs

if TYPE_CHECKING:
    from rl_trainer.algos.evaluation import PolicyEvaluation
    from rl_trainer.core.wrappers import HintObservation


def client_summary(stats: ClientStats, client_id: str | None) -> dict[str, Any]:
    """The hint client's counts and latency."""
    latency = stats.latency_ms or [0.0]
    return {
        "calls": stats.calls,
        "hints": stats.hints,
        "client_id": client_id,
        "fallbacks": dict(stats.fallbacks),
        "failures": dict(stats.failures),
        "late_calls": stats.late_calls,
        "sources": dict(stats.sources),
        "cache_hit_rate": round(stats.cache_hit_rate, 4),
        "near_hits": stats.near_hits,
        "near_hit_rate": round(stats.near_hit_rate, 4),
        "near_invalidations": stats.near_invalidations,
        "requests_sent": stats.sent,
        "failovers": stats.failovers,
        "latency_ms_p50": round(float(np.percentile(latency, 50)), 2),
        "latency_ms_p99": round(float(np.percentile(latency, 99)), 2),
    }


def run_summary(
    args: TrainArgs,
    *,
    run_dir: Path,
    config: dict[str, Any],
    resumed: list[int],
    episodes: EpisodeLog,
    model: Any,
    evaluation: PolicyEvaluation | None,
    hinted: HintObservation | None,
    schedule: HintSchedule,
    provider: HintProvider | None,
) -> dict[str, Any]:
    """The summary of the run ``args`` (resolved) made in ``run_dir``; an LLM run's client is
    asked for the server's student figures, then closed."""
    seed = config["seed"]
    summary = {"run": str(run_dir), "method": config["method"], "env": args.env}
    # The run's full settings, so that a committed summary says how it was made (results/
    # keeps summaries and episodes only) and a report need not parse method labels.
    summary["config"] = config
    summary["domain"] = args.domain
    if has_opponent(args):
        summary["opponent"] = opponent_of(args)
    summary["torch_threads"] = threads.current()  # what the run really used
    summary |= {"algo": args.algo, "seed": seed, "frames": args.frames}
    summary["resumed_from"] = resumed  # the checkpoints' frames, one per resumption
    summary |= summarize(episodes.episodes, args.metrics_window)
    if args.hints != "none":
        summary["hint_use"] = args.hint_use
        policy = getattr(model, "policy", None)  # our REINFORCE and masked DQN have none
        summary |= {"hint_prior": trust} if (trust := hint_modules(policy)) else {}
    if evaluation is not None:
        summary["evaluation"] = evaluation.summary()
    if hinted is not None:
        summary["hint_unavailable"] = dict(sorted(hinted.unavailable.items()))
        summary["schedule"] = schedule.summary()
        if args.hint_quality:
            summary["hint_quality"] = hinted.quality.summary(domain_of(args).actions)
    client_stats = provider.client.stats if isinstance(provider, ServerHints) else None
    if isinstance(provider, ServerHints):
        summary["client"] = client_summary(provider.client.stats, args.client_id)
        # The server's student, as it stands at the run's end: its figures are the server's,
        # over its life (a sweep's runs and seeds share it); None from an older server or
        # one that is gone.
        summary["student"] = provider.client.student_status()
        provider.client.close()
    if hinted is not None:
        summary["ledger"] = ledger(schedule, hinted.unavailable, client_stats, args.price_per_mtok)
    return summary
