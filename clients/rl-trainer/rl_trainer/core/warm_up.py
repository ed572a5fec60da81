"""A local hint server's first batch: the trainer waits for it, and sets the deadline from it.

The model's speed depends on the machine: the embedded model answers a batch of 4 hints in
1.3 to 2.2 s on two idle cores, and in more than 2.5 s once the trainer competes for them,
so a fixed deadline misses every hint on one machine and waits needlessly on another. A run
that starts its own server therefore sends it one batch of the run's own shape first (its
first states, ``n_envs`` of them, with its prompt options), waits for the answer with the
longest deadline the wire allows, and, unless the user gave ``--deadline-ms``, takes
``HEADROOM`` times that latency as the deadline, at least ``MIN_DEADLINE_MS`` and at most
``MAX_AUTO_DEADLINE_MS``. The headroom covers the trainer competing for the cores once
training starts, which the warm-up batch does not meet.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import httpx

from hintrl_schemas.base import MAX_DEADLINE_MS
from rl_trainer.core.local_server import ServerDidNotStart

DEFAULT_DEADLINE_MS = 2500
"""The deadline of a run whose server is not its own, unless ``--deadline-ms`` says."""
HEADROOM = 3.0
MIN_DEADLINE_MS = 2500
MAX_AUTO_DEADLINE_MS = 30_000


@dataclass(frozen=True)
class WarmUp:
    """The warm-up batch: how many hints, how long the server took, the deadline chosen."""

    hints: int
    latency_s: float
    deadline_ms: int
    """The run's deadline: chosen from the latency, or the one the user gave."""
    given: bool
    """Whether the user gave the deadline (``--deadline-ms``)."""

    @property
    def hints_per_s(self) -> float:
        return self.hints / self.latency_s if self.latency_s > 0 else float("inf")

    def describe(self) -> str:
        """What the user reads before training starts."""
        took = (
            f"local hint server: its warm-up batch of {self.hints} hints took "
            f"{self.latency_s:.2f} s ({self.hints_per_s:.1f} hints/s)"
        )
        if self.given:
            return f"{took}; the deadline is {self.deadline_ms:,} ms, as --deadline-ms says"
        return (
            f"{took}; deadline {self.deadline_ms:,} ms: {HEADROOM:g}x that, at least "
            f"{MIN_DEADLINE_MS:,} and at most {MAX_AUTO_DEADLINE_MS:,} ms, since training "
            "will compete for the cores (--deadline-ms sets it)"
        )


def choose_deadline_ms(latency_s: float) -> int:
    """``HEADROOM`` times the warm-up latency, within the bounds.

    >>> choose_deadline_ms(0.01), choose_deadline_ms(1.62), choose_deadline_ms(60.0)
    (2500, 4860, 30000)
    """
    wanted = round(HEADROOM * latency_s * 1000)
    return int(min(MAX_AUTO_DEADLINE_MS, max(MIN_DEADLINE_MS, wanted)))


def warm_up(url: str, requests: list[dict[str, Any]], *, api_key: str | None = None) -> float:
    """Sends the batch and waits for every hint; returns the seconds it took.

    Raises ``ServerDidNotStart`` when the server does not answer it with hints in time.
    """
    headers = {"authorization": f"Bearer {api_key}"} if api_key else {}
    started = time.perf_counter()
    try:
        response = httpx.post(
            f"{url}/v1/hints",
            json={"requests": requests},
            headers=headers,
            timeout=MAX_DEADLINE_MS / 1000 + 10,
        )
        hints = response.json()["hints"] if response.status_code == 200 else None
    except (httpx.HTTPError, ValueError, KeyError, TypeError) as exc:
        raise ServerDidNotStart(f"the local hint server failed its warm-up batch: {exc}") from exc
    latency = time.perf_counter() - started
    if hints is None:
        raise ServerDidNotStart(
            f"the local hint server answered its warm-up batch with HTTP "
            f"{response.status_code}: {response.text[:200]}"
        )
    late = sum(1 for h in hints if h.get("reason") == "timeout")
    if late == len(hints):
        raise ServerDidNotStart(
            f"the local hint server did not answer its warm-up batch of {len(hints)} hints "
            f"within {MAX_DEADLINE_MS / 1000:.0f} s"
        )
    return latency
