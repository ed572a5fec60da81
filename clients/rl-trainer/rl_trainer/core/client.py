"""The trainer's HTTP client for the hint server(s): it never raises into the training loop.

- Transport: one kept-alive ``http.client`` connection per server (the standard library,
  no pool to manage). On this hot path (a batch of 8 Minigrid states over loopback) it took
  1.7 ms per call against httpx's 2.4 to 3.0 ms at a load average of 7; at a load average of
  16 urllib3 measured fastest (BENCHMARKS.md, trainer section): both are far under httpx,
  and the near cache removes the call for a warm state. A connection the server closed while
  idle is reopened once, transparently.
- Near cache (``near_cache`` > 0): a bounded LRU in the trainer, keyed on exactly the
  server's cache key (``hintrl_schemas.cache_key``: the request's canonical wire form, the
  model id, the prompt template and rule versions, the decoding parameters). The server
  publishes those parameters in ``/readyz`` and names them (``key_id``) in a header of every
  hint response; the client reads them again every ``key_refresh_s`` and whenever the header
  changes, and empties its near cache when they change. Only available hints enter it, as on
  the server, and never the server's student's (issue 28): those change as the student
  learns, and the server answers them at once anyway, so keeping one would only hold a
  worse answer in place of the model's. A call whose states all hit it sends nothing.
- Several servers: calls go round robin over the URLs given; each server has its own circuit
  breaker, and a call refused by one (connection refused or reset, a 5xx) is sent at once to
  the next, so a dead replica costs no hint while another serves.
- Failures: each call has a deadline; any failure (refused, timed out, a 4xx/5xx, a body that
  is not hints) answers every request of the call with the neutral hint and is counted.
  After ``breaker_failures`` failed calls in a row a server's breaker opens: for a rest no
  request is sent to it, then the next call is its one probe. A probe answered in time
  closes the breaker and the next rest starts again from its base; a probe that times out
  opens it for twice the last rest, up to ``max_rest`` times the HTTP timeout (a refused
  probe costs nothing, so the rest after it stays at its base). So a server that
  recovers is used again within one rest (seconds at first), and one that stays slow is
  probed less and less often: at the cap, a probe costs one timeout per ``max_rest``
  timeouts of training. A call whose every hint missed its deadline counts as failed too: a
  server too slow to answer in time costs the trainer its wait and gives nothing. The first
  rest is short (``breaker_reset_s``) after a refused connection, which costs nothing to
  retry, and ``slow_rest`` times the HTTP timeout after timeouts.
- The student (issue 28): a hint the server's student was unsure of (reason ``unsure``) is a
  neutral answer given at once, not a late one: a call of only those rests no server.
  ``student_status`` reads the server's student figures (``GET /v1/student``) once, at the
  end of a run.
- Late answers: a hint that missed its deadline is still computed on the server (its cache
  keeps it). With a near cache, the client asks for such hints again in the background, with
  a long deadline, and puts the answers into the near cache as they land, so that the next
  visit to the state is answered. At most one late call per server is in flight (a late call
  due while one is in flight is dropped and counted); it runs on a thread of its own with a
  connection of its own, and its failures are counted, never raised.
"""

from __future__ import annotations

import copy
import http.client
import logging
import queue
import threading
import time
import urllib.parse
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any, Literal, NamedTuple, Protocol

import msgspec
import orjson
from cachetools import LRUCache
from pydantic import TypeAdapter, ValidationError

from hintrl_schemas import DOMAINS, Hint, HintSource, UnavailableReason, cache_key
from hintrl_schemas.base import MAX_DEADLINE_MS
from hintrl_schemas.domains import WireRequest

log = logging.getLogger(__name__)

_hints = TypeAdapter(list[Hint])
_JSON = {"content-type": "application/json"}
_wire = msgspec.json.Decoder(WireRequest)
_DOMAIN_OF = {spec.wire_model: name for name, spec in DOMAINS.items()}
KEY_HEADER = "x-hint-key-id"
"""The response header that names the server's cache-key parameters (``/readyz``'s
``key.id``)."""


class Response(NamedTuple):
    status: int
    headers: Mapping[str, str]
    """Lower-case names."""
    body: bytes


class Transport(Protocol):
    """One server's connection. Raises ``TimeoutError`` past the timeout and ``OSError`` or
    ``http.client.HTTPException`` when the server cannot be reached."""

    def request(
        self, method: str, path: str, body: bytes | None, headers: Mapping[str, str]
    ) -> Response: ...

    def close(self) -> None: ...


# A kept-alive connection the server closed while idle fails at its next use like this.
_STALE = (BrokenPipeError, ConnectionResetError, http.client.BadStatusLine)


class HTTPTransport:
    """A kept-alive ``http.client`` connection to one server, reopened when it went stale."""

    def __init__(self, base_url: str, timeout_s: float) -> None:
        url = urllib.parse.urlsplit(base_url)
        if url.scheme not in ("http", "https") or not url.hostname:
            raise ValueError(f"not an http(s) URL: {base_url!r}")
        self._cls = (
            http.client.HTTPSConnection if url.scheme == "https" else http.client.HTTPConnection
        )
        self._host, self._port = url.hostname, url.port
        self._prefix = url.path.rstrip("/")
        self._timeout_s = timeout_s
        self._conn: http.client.HTTPConnection | None = None

    def request(
        self, method: str, path: str, body: bytes | None, headers: Mapping[str, str]
    ) -> Response:
        reused = self._conn is not None
        try:
            return self._once(method, path, body, headers)
        except _STALE:
            self.close()
            if not reused:
                raise
            return self._once(method, path, body, headers)  # hints are safe to ask twice
        except BaseException:
            self.close()
            raise

    def _once(
        self, method: str, path: str, body: bytes | None, headers: Mapping[str, str]
    ) -> Response:
        if self._conn is None:
            self._conn = self._cls(self._host, self._port, timeout=self._timeout_s)
        self._conn.request(method, self._prefix + path, body, dict(headers))
        response = self._conn.getresponse()
        content = response.read()
        names = {k.lower(): v for k, v in response.getheaders()}
        if response.will_close:
            self.close()
        return Response(response.status, names, content)

    def close(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None


@dataclass
class ClientStats:
    calls: int = 0
    """Calls asked of the client (one per vector step with hints due)."""
    hints: int = 0
    failures: Counter[str] = field(default_factory=Counter)
    """Failed calls, by what went wrong."""
    fallbacks: Counter[str] = field(default_factory=Counter)
    """Neutral hints handed out, by reason (server-side ones included)."""
    sources: Counter[str] = field(default_factory=Counter)
    """Hints the server answered, by source (cache, model, mock, fallback, student)."""
    near_hits: int = 0
    """Hints answered by the near cache, without a round trip."""
    near_invalidations: int = 0
    """Times the near cache was emptied because a server's key parameters changed."""
    sent: int = 0
    """Requests (HTTP calls) sent to a server."""
    failovers: int = 0
    """Calls sent on to another server after one refused them."""
    late_calls: int = 0
    """Calls answered in full with hints that missed their deadline on the server."""
    rests: int = 0
    """Times a server's breaker opened (after failures, or a failed probe)."""
    rested_hints: int = 0
    """Hints not asked because every server was resting (neither sent nor near-cached)."""
    late_sent: int = 0
    """Late calls sent: hints that missed their deadline, asked again in the background."""
    late_answers: int = 0
    """Hints that entered the near cache from a late call."""
    late_dropped: int = 0
    """Late calls not made because one was already in flight to that server."""
    latency_ms: list[float] = field(default_factory=list)
    """Wall time of each call that reached a server."""
    usage: dict[str, float] = field(default_factory=dict)
    """The servers' reported model usage: prompt_tokens, completion_tokens, model_ms."""
    models: Counter[str] = field(default_factory=Counter)
    """Prompts computed, by the model that computed them."""

    def state_dict(self) -> dict[str, Any]:
        """Every count, copied, for a checkpoint."""
        return {f.name: copy.deepcopy(getattr(self, f.name)) for f in fields(self)}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        for f in fields(self):
            if f.name in state:
                setattr(self, f.name, copy.deepcopy(state[f.name]))

    @property
    def cache_hit_rate(self) -> float:
        """The share of the server's answers that came from its cache."""
        answered = sum(self.sources.values())
        return self.sources["cache"] / answered if answered else 0.0

    @property
    def near_hit_rate(self) -> float:
        """The share of available or asked hints the near cache answered."""
        asked = self.near_hits + sum(self.sources.values())
        return self.near_hits / asked if asked else 0.0


def _missed(hint: Hint) -> bool:
    return not hint.available and hint.reason is UnavailableReason.timeout


def _source(hint: Hint) -> str:
    """Whom ``ClientStats.sources`` counts for ``hint``: a neutral hint is the server's
    fallback, whichever part of it gave up (an unsure student too), so that ``student``
    counts only the hints the student answered."""
    if not hint.available and hint.source is HintSource.student:
        return HintSource.fallback.value
    return hint.source.value


def _keeps(hint: Hint) -> bool:
    """Whether the near cache keeps ``hint``: an available answer that stays as it is (a
    student's changes as the student learns)."""
    return hint.available and hint.source is not HintSource.student


class _AllLate(Exception):
    """Every hint of a call missed its deadline on the server (a failure for the breaker)."""

    def __init__(self, hints: list[Hint]) -> None:
        super().__init__(f"all {len(hints)} hints timed out on the server")
        self.hints = hints


class _Refused(Exception):
    """A server did not take the call (unreachable, or a 5xx): another may."""

    def __init__(self, failure: str, reason: UnavailableReason) -> None:
        super().__init__(failure)
        self.failure = failure
        self.reason = reason


class _Failed(Exception):
    """The call failed in a way another server would not mend (a timeout, a bad body)."""

    def __init__(self, failure: str, reason: UnavailableReason) -> None:
        super().__init__(failure)
        self.failure = failure
        self.reason = reason


@dataclass(frozen=True)
class KeyParams:
    """What the server's cache key is made of besides the request (``/readyz``'s ``key``)."""

    id: str
    model: str
    decoding: Mapping[str, Any]
    templates: Mapping[str, str]
    """Template version per domain (the template's and the domain rule's versions)."""


BreakerState = Literal["closed", "open"]


class Breaker:
    """One server's circuit breaker, on an injected clock (seconds, monotonic).

    Closed, it counts failed calls in a row; at ``fail_max`` it opens for a rest (the base
    the failure names). Open, it refuses calls until the rest is over; the first call after
    it is the probe. A probe that answers closes it (and the next rest starts from its base
    again); a probe that fails slowly opens it for twice the last rest, at most ``cap_s``
    (a refused probe costs nothing, so its rest stays at the base).
    """

    def __init__(self, fail_max: int, cap_s: float, clock: Callable[[], float]) -> None:
        self.fail_max = fail_max
        self.cap_s = cap_s
        self.clock = clock
        self.state: BreakerState = "closed"
        self.failures = 0
        """Failed calls in a row."""
        self.rest_s = 0.0
        """The current (or last) rest; 0 until the breaker first opens."""
        self.rest_until = -float("inf")

    def resting(self) -> bool:
        return self.state == "open" and self.clock() < self.rest_until

    def probing(self) -> bool:
        """Whether the next call is the probe after a rest."""
        return self.state == "open" and not self.resting()

    def succeeded(self) -> None:
        self.state = "closed"
        self.failures = 0
        self.rest_s = 0.0

    def failed(self, base_rest_s: float, *, slow: bool = True) -> bool:
        """Counts a failed call (``slow``: it cost its wait); True when it opened the
        breaker (a new rest)."""
        self.failures += 1
        if self.probing():
            grown = 2 * self.rest_s if slow else 0.0
            rest = min(self.cap_s, max(base_rest_s, grown))
        elif self.state == "closed" and self.failures >= self.fail_max:
            rest = min(self.cap_s, base_rest_s)
        else:
            return False
        self.state = "open"
        self.rest_s = rest
        self.rest_until = self.clock() + rest
        return True


class _Server:
    """One server: its connection, its breaker, its late call, its cache-key parameters."""

    def __init__(self, url: str, transport: Transport, breaker: Breaker) -> None:
        self.url = url
        self.transport = transport
        self.breaker = breaker
        self.key: KeyParams | None = None
        self.key_checked = -float("inf")
        self.late: Transport | None = None
        """The late calls' own connection, made at the first late call."""
        self.late_in_flight = False


class _LateAnswer(NamedTuple):
    """What a late call brought back (``hints`` None when it failed)."""

    server: _Server
    key_id: str
    keys: list[str]
    hints: list[Hint] | None


class HintClient:
    def __init__(
        self,
        base_url: str | Sequence[str],
        *,
        timeout_s: float = 1.0,
        breaker_failures: int = 3,
        breaker_reset_s: float = 1.0,
        slow_rest: float = 2.0,
        max_rest: float = 10.0,
        api_key: str | None = None,
        client_id: str | None = None,
        min_confidence: float | None = None,
        near_cache: int = 0,
        key_refresh_s: float = 5.0,
        late_deadline_ms: int | None = None,
        transport: Callable[[str], Transport] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """``base_url``: one server's URL or several (round robin). ``near_cache``: how many
        hints the near cache keeps (0: none, and no late calls). ``min_confidence``: the
        server's confidence gate for this client's hints, sent with every call
        (``X-Min-Confidence``; unset: the server's own); the near cache keeps only hints that
        passed it, so it needs no gate of its own. ``late_deadline_ms``: the
        deadline of a late call (unset: ten HTTP timeouts, at most the wire's 60 s).
        ``transport`` makes a server's connection from its URL (tests; a late call gets a
        connection of its own from it); by default ``HTTPTransport``, with a late call's
        timeout for late calls. ``clock`` tells the breakers' time (tests)."""
        urls = [base_url] if isinstance(base_url, str) else list(base_url)
        if not urls:
            raise ValueError("the client needs at least one server URL")
        self._headers = dict(_JSON)
        if api_key:
            self._headers["authorization"] = f"Bearer {api_key}"
        if client_id:
            self._headers["x-client-id"] = client_id
        if min_confidence is not None:
            self._headers["x-min-confidence"] = repr(float(min_confidence))
        self.timeout_s = timeout_s
        self.breaker_reset_s = breaker_reset_s
        self.slow_reset_s = max(breaker_reset_s, slow_rest * timeout_s)
        self.max_rest_s = max(self.slow_reset_s, max_rest * timeout_s)
        self.key_refresh_s = key_refresh_s
        self.late_deadline_ms = late_deadline_ms or min(MAX_DEADLINE_MS, int(10_000 * timeout_s))
        late_timeout_s = self.late_deadline_ms / 1000 + 1.0
        make = transport or (lambda url: HTTPTransport(url, timeout_s))
        self._make_late = transport or (lambda url: HTTPTransport(url, late_timeout_s))
        self._clock = clock
        self._servers = [
            _Server(u, make(u), Breaker(breaker_failures, self.max_rest_s, clock)) for u in urls
        ]
        self._next = 0
        self.near: LRUCache[str, Hint] | None = LRUCache(near_cache) if near_cache else None
        self._landed: queue.SimpleQueue[_LateAnswer] = queue.SimpleQueue()
        self._late_threads: list[threading.Thread] = []
        self.stats = ClientStats()

    @property
    def breaker(self) -> Breaker:
        """The first server's breaker (the only one, with one URL)."""
        return self._servers[0].breaker

    def resting(self) -> bool:
        """Whether every server's breaker is open and resting: a call would send nothing."""
        return all(s.breaker.resting() for s in self._servers)

    def skip(self, n: int) -> list[Hint]:
        """``n`` neutral hints for a call not made while resting (the requests need not be
        built: for a Minigrid batch that is most of the cost of a step)."""
        self.stats.calls += 1
        self.stats.rested_hints += n
        return self._neutral(n, "breaker_open", UnavailableReason.unreachable)

    def hints(self, requests: Sequence[dict[str, Any]]) -> list[Hint]:
        """One hint per request, in order; the neutral hint for each on any failure."""
        if not requests:
            return []
        self.stats.calls += 1
        self._take_landed()
        order = self._order()
        if not order and self.near is None:
            self.stats.rested_hints += len(requests)
            return self._neutral(len(requests), "breaker_open", UnavailableReason.unreachable)
        # orjson: a tenth of the stdlib's time for Minigrid's image lists.
        encoded = [orjson.dumps(r) for r in requests]
        out: list[Hint | None] = [None] * len(requests)
        # While every server rests, the near cache still answers what it knows.
        keys = self._near_keys(encoded, order[0] if order else self._servers[0], fetch=bool(order))
        if keys is not None:
            assert self.near is not None
            for i, key in enumerate(keys):
                out[i] = self.near.get(key)
        pending = [i for i, hint in enumerate(out) if hint is None]
        self.stats.near_hits += len(requests) - len(pending)
        self.stats.hints += len(requests) - len(pending)
        if pending and not order:
            self.stats.rested_hints += len(pending)
            neutral = self._neutral(len(pending), "breaker_open", UnavailableReason.unreachable)
            for i, hint in zip(pending, neutral, strict=True):
                out[i] = hint
        elif pending:
            body = b'{"requests":[' + b",".join(encoded[i] for i in pending) + b"]}"
            answered, server, slow = self._send(order, body, len(pending))
            # The keys were made with the first server's parameters: another server's
            # answers enter the near cache only when its parameters are the same.
            keep = keys is not None and self._same_key(server, order[0])
            for i, hint in zip(pending, answered, strict=True):
                out[i] = hint
                if keep and self.near is not None and keys is not None and _keeps(hint):
                    self.near[keys[i]] = hint
            if keys is not None and slow is not None and self._same_key(slow, order[0]):
                late = [i for i, h in zip(pending, answered, strict=True) if _missed(h)]
                if late:
                    self._ask_late(slow, [requests[i] for i in late], [keys[i] for i in late])
        return [h for h in out if h is not None]

    @staticmethod
    def _same_key(server: _Server | None, first: _Server) -> bool:
        return (
            server is not None
            and server.key is not None
            and first.key is not None
            and server.key.id == first.key.id
        )

    # Servers -------------------------------------------------------------------------------

    def _order(self) -> list[_Server]:
        """The servers not resting, starting with the next in the round."""
        n = len(self._servers)
        start = self._next
        self._next = (self._next + 1) % n
        rotated = self._servers[start:] + self._servers[:start]
        return [s for s in rotated if not s.breaker.resting()]

    def _send(
        self, order: list[_Server], body: bytes, n: int
    ) -> tuple[list[Hint], _Server | None, _Server | None]:
        """The hints of one call, from the first server in ``order`` that takes it; that
        server (None when every hint is neutral); and the server that answered or timed out
        (None when none did: some of its hints may come late)."""
        refused: _Refused | None = None
        for k, server in enumerate(order):
            if k:
                self.stats.failovers += 1
            try:
                hints = self._call(server, body, n)
            except _Refused as exc:
                refused = exc
                continue
            except _Failed as exc:
                slow = server if exc.reason is UnavailableReason.timeout else None
                return self._neutral(n, exc.failure, exc.reason), None, slow
            return hints, server, server
        assert refused is not None
        return self._neutral(n, refused.failure, refused.reason), None, None

    def _failed(self, server: _Server, base_rest_s: float, *, slow: bool) -> None:
        if server.breaker.failed(base_rest_s, slow=slow):
            self.stats.rests += 1

    def _call(self, server: _Server, body: bytes, n: int) -> list[Hint]:
        started = time.perf_counter()
        self.stats.sent += 1
        try:
            try:
                response = server.transport.request("POST", "/v1/hints", body, self._headers)
            except TimeoutError:
                raise _Failed("timeout", UnavailableReason.timeout) from None
            except (OSError, http.client.HTTPException) as exc:
                raise _Refused(type(exc).__name__, UnavailableReason.unreachable) from None
            if response.status >= 500:
                raise _Refused(f"http_{response.status}", UnavailableReason.backend_error)
            if response.status >= 400:
                raise _Failed(f"http_{response.status}", UnavailableReason.backend_error)
            hints, usage = self._parse(response.body, n)
            if all(h.reason is UnavailableReason.timeout for h in hints):
                raise _AllLate(hints)
        except _AllLate as late:
            self._failed(server, self.slow_reset_s, slow=True)
            hints, usage = late.hints, None
            self.stats.late_calls += 1
        except _Failed as exc:
            timeout = exc.failure == "timeout"
            rest = self.slow_reset_s if timeout else self.breaker_reset_s
            self._failed(server, rest, slow=timeout)
            raise
        except _Refused:
            self._failed(server, self.breaker_reset_s, slow=False)
            raise
        else:
            server.breaker.succeeded()
        self.stats.latency_ms.append((time.perf_counter() - started) * 1000)
        self._check_key(server, response.headers.get(KEY_HEADER))
        self.stats.hints += len(hints)
        for hint in hints:
            self.stats.sources[_source(hint)] += 1
            if hint.reason is not None:
                self.stats.fallbacks[hint.reason.value] += 1
        if usage:
            self._add_usage(usage)
        return hints

    def _parse(self, content: bytes, n: int) -> tuple[list[Hint], dict[str, Any] | None]:
        try:
            body = orjson.loads(content)
            hints = _hints.validate_python(body["hints"])
            if len(hints) != n:
                raise ValueError(f"{len(hints)} hints for {n} requests")
            usage = body.get("usage")
        except (ValueError, KeyError, TypeError, ValidationError, orjson.JSONDecodeError) as exc:
            log.warning("the hint server's answer is not hints: %s", exc)
            raise _Failed("bad_body", UnavailableReason.backend_error) from None
        return hints, usage if isinstance(usage, dict) else None

    def _add_usage(self, usage: dict[str, Any]) -> None:
        for name in ("prompt_tokens", "completion_tokens", "model_ms"):
            value = usage.get(name)
            if isinstance(value, int | float):
                self.stats.usage[name] = self.stats.usage.get(name, 0) + value
        prompts, model = usage.get("prompts"), usage.get("model")
        if isinstance(model, str) and isinstance(prompts, int):
            self.stats.models[model] += prompts

    # Near cache ------------------------------------------------------------------------------

    def _near_keys(
        self, encoded: list[bytes], server: _Server, *, fetch: bool = True
    ) -> list[str] | None:
        """The server's cache key of each request, or None when there is no near cache or
        the server's key parameters are unknown (read again when stale, if ``fetch``)."""
        if self.near is None:
            return None
        if fetch and self._clock() - server.key_checked > self.key_refresh_s:
            self._fetch_key(server)
        params = server.key
        if params is None:
            return None
        keys = []
        for raw in encoded:
            try:
                wire = _wire.decode(raw)
                template = params.templates[_DOMAIN_OF[type(wire)]]
            except (msgspec.MsgspecError, KeyError):
                return None  # the server will say what is wrong with it
            keys.append(
                cache_key(
                    wire,
                    model_id=params.model,
                    template_version=template,
                    decoding=params.decoding,
                )
            )
        return keys

    def _check_key(self, server: _Server, key_id: str | None) -> None:
        known = server.key.id if server.key is not None else None
        if self.near is not None and key_id is not None and key_id != known:
            self._fetch_key(server)

    def _fetch_key(self, server: _Server) -> None:
        server.key_checked = self._clock()
        try:
            response = server.transport.request("GET", "/readyz", None, self._headers)
            key = orjson.loads(response.body)["key"] if response.status == 200 else None
            params = (
                None
                if key is None
                else KeyParams(
                    id=str(key["id"]),
                    model=str(key["model"]),
                    decoding=dict(key["decoding"]),
                    templates={str(k): str(v) for k, v in key["templates"].items()},
                )
            )
        except (OSError, http.client.HTTPException, ValueError, KeyError, TypeError) as exc:
            # Unreachable for now: the parameters last read still hold.
            log.debug("no cache-key parameters from %s: %s", server.url, exc)
            return
        previous = server.key
        server.key = params
        if previous is not None and (params is None or params.id != previous.id):
            # A new model, template or rule: every answer kept may be stale.
            assert self.near is not None
            self.near.clear()
            self.stats.near_invalidations += 1

    # Late answers ------------------------------------------------------------------------------

    def _ask_late(
        self, server: _Server, requests: Sequence[dict[str, Any]], keys: list[str]
    ) -> None:
        """Asks ``server`` again, in the background, for hints that missed their deadline."""
        if server.late_in_flight:
            self.stats.late_dropped += 1
            return
        assert server.key is not None
        server.late_in_flight = True
        self.stats.late_sent += 1
        deadline_ms = self.late_deadline_ms
        body = orjson.dumps({"requests": [{**r, "deadline_ms": deadline_ms} for r in requests]})
        if server.late is None:
            server.late = self._make_late(server.url)
        key_id = server.key.id
        late = server.late

        def call() -> None:
            hints: list[Hint] | None = None
            try:
                response = late.request("POST", "/v1/hints", body, self._headers)
                if response.status == 200:
                    hints = _hints.validate_python(orjson.loads(response.body)["hints"])
            except Exception as exc:  # counted as a lost late call, never raised
                log.debug("a late call to %s failed: %s", server.url, exc)
                late.close()
            self._landed.put(_LateAnswer(server, key_id, keys, hints))

        thread = threading.Thread(target=call, name="hint-late-call", daemon=True)
        self._late_threads = [t for t in self._late_threads if t.is_alive()] + [thread]
        thread.start()

    def _take_landed(self) -> None:
        """Puts the late answers that have landed into the near cache."""
        while True:
            try:
                landed = self._landed.get_nowait()
            except queue.Empty:
                return
            landed.server.late_in_flight = False
            key = landed.server.key
            if landed.hints is None:
                self.stats.failures["late_call"] += 1
            elif self.near is not None and key is not None and key.id == landed.key_id:
                for k, hint in zip(landed.keys, landed.hints, strict=False):
                    if _keeps(hint):
                        self.near[k] = hint
                        self.stats.late_answers += 1

    def settle(self, timeout_s: float | None = None) -> None:
        """Waits for the late calls in flight and takes in their answers (the end of a
        run, and tests)."""
        for thread in self._late_threads:
            thread.join(timeout_s)
        self._take_landed()

    # The server's student ------------------------------------------------------------------

    def student_status(self) -> dict[str, Any] | None:
        """The first server's ``GET /v1/student`` (its student's agreement with the model,
        its teacher's calls), or None when it has no such route (an older server: 404), is
        gone, or answers something that is not a JSON object. Never raises: a run's end
        must not fail for a figure the run does not depend on."""
        server = self._servers[0]
        try:
            response = server.transport.request("GET", "/v1/student", None, self._headers)
            if response.status != 200:
                return None
            body = orjson.loads(response.body)
        except (OSError, http.client.HTTPException, orjson.JSONDecodeError) as exc:
            log.debug("no student figures from %s: %s", server.url, exc)
            return None
        return body if isinstance(body, dict) else None

    # Fallbacks -------------------------------------------------------------------------------

    def _neutral(self, n: int, failure: str, reason: UnavailableReason) -> list[Hint]:
        self.stats.failures[failure] += 1
        self.stats.fallbacks[reason.value] += n
        self.stats.hints += n
        return [Hint.neutral(reason)] * n

    def close(self) -> None:
        for server in self._servers:
            server.transport.close()
            if server.late is not None and not server.late_in_flight:
                server.late.close()

    def __enter__(self) -> HintClient:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()
