"""The trainer's HTTP client for the hint server: it never raises into the training loop.

One pooled synchronous ``httpx.Client`` (on this hot path an async client with many
requests in flight was over ten times slower). Each call has a deadline; any failure (refused,
timed out, a 4xx/5xx, a body that is not hints) answers every request with the neutral hint
and is counted. After ``breaker_failures`` failed calls in a row the circuit breaker opens:
for a while no request is sent at all, then one probe decides whether it closes. A call whose
every hint missed its deadline counts as failed too: a server too slow to answer in time
costs the trainer its wait and gives nothing. The rest is short (``breaker_reset_s``) after a
refused connection, which costs nothing to retry, and ``slow_rest`` times the HTTP timeout
after timeouts, so that probing a slow server costs a few percent of the training time.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import httpx
import orjson
import pybreaker
from pydantic import TypeAdapter, ValidationError

from hintrl_schemas import Hint, UnavailableReason

log = logging.getLogger(__name__)

_hints = TypeAdapter(list[Hint])
_JSON = {"content-type": "application/json"}


@dataclass
class ClientStats:
    calls: int = 0
    hints: int = 0
    failures: Counter[str] = field(default_factory=Counter)
    """Failed calls, by what went wrong."""
    fallbacks: Counter[str] = field(default_factory=Counter)
    """Neutral hints handed out, by reason (server-side ones included)."""
    sources: Counter[str] = field(default_factory=Counter)
    """Hints the server answered, by source (cache, model, mock, fallback)."""
    late_calls: int = 0
    """Calls answered in full with hints that missed their deadline on the server."""
    latency_ms: list[float] = field(default_factory=list)
    """Wall time of each call that reached the server."""

    @property
    def cache_hit_rate(self) -> float:
        """The share of the server's answers that came from its cache."""
        answered = sum(self.sources.values())
        return self.sources["cache"] / answered if answered else 0.0


class _AllLate(Exception):
    """Every hint of a call missed its deadline on the server (a failure for the breaker)."""

    def __init__(self, hints: list[Hint]) -> None:
        super().__init__(f"all {len(hints)} hints timed out on the server")
        self.hints = hints


class HintClient:
    def __init__(
        self,
        base_url: str,
        *,
        timeout_s: float = 1.0,
        breaker_failures: int = 3,
        breaker_reset_s: float = 1.0,
        slow_rest: float = 10.0,
        api_key: str | None = None,
        client_id: str | None = None,
        transport: httpx.BaseTransport | None = None,
    ) -> None:
        headers = {}
        if api_key:
            headers["authorization"] = f"Bearer {api_key}"
        if client_id:
            headers["x-client-id"] = client_id
        self.timeout_s = timeout_s
        self.breaker_reset_s = breaker_reset_s
        self.slow_reset_s = max(breaker_reset_s, slow_rest * timeout_s)
        self._http = httpx.Client(
            base_url=base_url,
            headers=headers,
            timeout=timeout_s,
            limits=httpx.Limits(max_connections=4, max_keepalive_connections=4),
            transport=transport,
        )
        # The call that trips the breaker keeps its own error, so it is counted as what it was.
        self.breaker = pybreaker.CircuitBreaker(
            fail_max=breaker_failures, reset_timeout=breaker_reset_s, throw_new_error_on_trip=False
        )
        self.stats = ClientStats()
        self._rest_until = 0.0

    def resting(self) -> bool:
        """Whether the breaker is open and its rest not over: a call would send nothing."""
        return time.monotonic() < self._rest_until

    def skip(self, n: int) -> list[Hint]:
        """``n`` neutral hints for a call not made while resting (the requests need not be
        built: for a Minigrid batch that is most of the cost of a step)."""
        self.stats.calls += 1
        return self._neutral(n, "breaker_open", UnavailableReason.unreachable)

    def hints(self, requests: Sequence[dict[str, Any]]) -> list[Hint]:
        """One hint per request, in order; the neutral hint for each on any failure."""
        if not requests:
            return []
        self.stats.calls += 1
        if self.resting():
            return self._neutral(len(requests), "breaker_open", UnavailableReason.unreachable)
        started = time.perf_counter()
        try:
            with self.breaker.calling():
                # orjson: a tenth of the stdlib's time for Minigrid's image lists.
                body = orjson.dumps({"requests": list(requests)})
                response = self._http.post("/v1/hints", content=body, headers=_JSON)
                response.raise_for_status()
                hints = _hints.validate_python(orjson.loads(response.content)["hints"])
                if len(hints) != len(requests):
                    raise ValueError(f"{len(hints)} hints for {len(requests)} requests")
                if all(h.reason is UnavailableReason.timeout for h in hints):
                    raise _AllLate(hints)
        except pybreaker.CircuitBreakerError:
            return self._neutral(len(requests), "breaker_open", UnavailableReason.unreachable)
        except _AllLate as late:
            self._rest(self.slow_reset_s)
            hints = late.hints
            self.stats.late_calls += 1
        except httpx.TimeoutException:
            self._rest(self.slow_reset_s)
            return self._neutral(len(requests), "timeout", UnavailableReason.timeout)
        except httpx.TransportError as exc:
            self._rest(self.breaker_reset_s)
            failure = type(exc).__name__
            return self._neutral(len(requests), failure, UnavailableReason.unreachable)
        except httpx.HTTPStatusError as exc:
            self._rest(self.breaker_reset_s)
            status = exc.response.status_code
            return self._neutral(len(requests), f"http_{status}", UnavailableReason.backend_error)
        except (ValueError, KeyError, TypeError, ValidationError, orjson.JSONDecodeError) as exc:
            self._rest(self.breaker_reset_s)
            log.warning("the hint server's answer is not hints: %s", exc)
            return self._neutral(len(requests), "bad_body", UnavailableReason.backend_error)
        self.stats.latency_ms.append((time.perf_counter() - started) * 1000)
        self.stats.hints += len(hints)
        for hint in hints:
            self.stats.sources[hint.source.value] += 1
            if hint.reason is not None:
                self.stats.fallbacks[hint.reason.value] += 1
        return hints

    def _rest(self, seconds: float) -> None:
        """After a failed call: how long the breaker rests if this failure opened it."""
        self.breaker.reset_timeout = seconds
        if self.breaker.current_state == pybreaker.STATE_OPEN:
            self._rest_until = time.monotonic() + seconds

    def _neutral(self, n: int, failure: str, reason: UnavailableReason) -> list[Hint]:
        self.stats.failures[failure] += 1
        self.stats.fallbacks[reason.value] += n
        self.stats.hints += n
        return [Hint.neutral(reason)] * n

    def close(self) -> None:
        self._http.close()

    def __enter__(self) -> HintClient:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()
