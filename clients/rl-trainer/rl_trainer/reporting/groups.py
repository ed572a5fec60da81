"""Runs grouped by env, algorithm and method, and the spread over their seeds: what every
report reads (``rl_trainer.reporting.report`` and the tables beside it)."""

from __future__ import annotations

import json
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rl_trainer.running.runlog import read_episodes, summarize


@dataclass(frozen=True)
class Group:
    env: str
    algo: str
    method: str
    runs: tuple[Path, ...]
    summaries: tuple[dict[str, Any], ...]


def load_groups(runs_dir: Path) -> list[Group]:
    found: dict[tuple[str, str, str], list[tuple[Path, dict[str, Any]]]] = {}
    for path in sorted(runs_dir.rglob("summary.json")):
        # Success figures are recomputed from the episodes, so that runs summarised by an
        # older version still compare.
        summary = json.loads(path.read_text())
        summary |= summarize(read_episodes(path.parent / "episodes.csv"))
        env = summary["env"]
        if "opponent" in summary:  # a two-player game: each opponent is its own setting
            env = f"{env}-vs-{summary['opponent']}"
        key = (env, summary["algo"], summary["method"])
        found.setdefault(key, []).append((path.parent, summary))
    return [
        Group(*key, tuple(p for p, _ in runs), tuple(s for _, s in runs))
        for key, runs in found.items()
    ]


def seed_sd(values: Sequence[float] | np.ndarray, axis: int | None = None) -> np.ndarray:
    """The spread over seeds: the sample standard deviation (ddof 1), NaNs left out, 0 where
    fewer than two values are known. Every ± and band over seeds uses it."""
    data = np.asarray(values, dtype=np.float64)
    known = np.sum(~np.isnan(data), axis=axis)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # one seed: no spread, not a warning
        sd = np.nanstd(data, axis=axis, ddof=1)
    return np.where(known > 1, sd, 0.0)


def mean_sd(values: Sequence[float | None], scale: float = 1.0, digits: int = 1) -> str:
    """The seeds' mean ± their sample sd, the sd left out where one seed is known.

    >>> mean_sd([0.2, 0.3], 100), mean_sd([0.125], 100), mean_sd([None, 0.5], 100)
    ('25.0 ± 7.1', '12.5', '50.0 (1 never)')
    """
    known = [v * scale for v in values if v is not None]
    if not known:
        return "–"
    missing = len(values) - len(known)
    text = f"{np.mean(known):.{digits}f}"
    if len(known) > 1:  # one seed has no spread to show, and "± 0" would claim one
        text += f" ± {float(seed_sd(known)):.{digits}f}"
    return text + (f" ({missing} never)" if missing else "")
