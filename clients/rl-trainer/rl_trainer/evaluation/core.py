"""What every domain's ``hint-eval`` shares: asking the server, rates with their intervals,
and the CSV files."""

from __future__ import annotations

import csv
import math
import statistics
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import httpx
import numpy as np

Z95 = 1.959963984540054
"""The standard normal's 97.5% quantile, for two-sided 95% intervals."""

BOOTSTRAP_RESAMPLES = 2000

PRIMITIVE = "primitive"
"""The abstraction every domain has: answers that are its actions."""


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

    Of nothing (a source that never answered) both cells are empty.
    """
    if n == 0:
        return {f"{key}_pct": "", f"{key}_ci": ""}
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


def write_csv(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
