"""The hint service: cache, single-flight, micro-batching and deadlines. No HTTP in here.

A hint's path: the whole batch's keys are looked up at once (MGET); each missing state is
validated in full, then joins a computation already in flight for its key or starts one in
the micro-batcher; each request waits until its own deadline. A computation that outlives
its waiters still finishes and fills the cache, so the next visit of that state is a hit.
Only valid proposals are cached; fallbacks and errors never are. The cache write runs after
the batch's waiters are answered (a slow Redis must not delay a computed hint); until it has
finished, lookups read the written entries from memory, so no state is computed twice.

When the queue cannot take a batch's new states, the batch is still answered: its hits (and
its states already in flight) as usual, its other misses with the neutral ``overloaded``
hint. Only a batch with nothing to answer is refused whole (``Overloaded``, a 503).

With a student (``ServiceConfig.student``) a miss never waits for the model: a state whose
prompt the model answered already gets that answer; otherwise the student answers it at
once (``source: student``) or, below its confidence, the hint is neutral (``unsure``), and
the state joins the teacher's queue, from which the model's calls go in the background,
newest first, within the budget; every valid model answer trains the student. That
orchestration is ``hint_server.tutoring``'s; this module hands it the misses and answers.
Prompt-identical states share one model call (``prompt_sharing``): a second cache level
keyed on the rendered prompt, its allowed answers, the model and the decoding.
"""

from __future__ import annotations

import asyncio
import hashlib
import logging
import random
import time
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import msgspec
import orjson
from pydantic import ValidationError

from hint_server.backends import Backend, BackendAnswer, BackendRequest
from hint_server.batcher import BatcherClosed, MicroBatcher
from hint_server.cache import HintCache
from hint_server.gate import gated
from hint_server.hint_log import HintLog
from hint_server.metrics import Metrics
from hint_server.parsing import Proposal, action_distribution, parse_answer
from hint_server.prompts import RenderedPrompt, render, template_version
from hint_server.student import StudentAnswer, StudentConfig, Students
from hint_server.teacher import TeacherQueue
from hint_server.tutoring import TEACHER, Lesson, Tutor
from hintrl_schemas import DOMAINS, DomainSpec, Hint, HintSource, UnavailableReason, cache_key
from hintrl_schemas.base import HintRequestBase
from hintrl_schemas.cache_key import canonical_json, to_wire
from hintrl_schemas.protocol import Usage
from hintrl_schemas.wire import WireRequestBase

log = logging.getLogger(__name__)

ANONYMOUS = "anonymous"
"""The client id of requests that send no ``X-Client-Id``; they share one lane."""
PROMPT_PREFIX = "prompt:"
"""Cache keys of the prompt level (a state's keys are bare hex digests)."""

Outcome = Proposal | UnavailableReason

_SPEC_BY_WIRE = {spec.wire_model: spec for spec in DOMAINS.values()}
_TEMPLATE_VERSIONS = {name: template_version(spec) for name, spec in DOMAINS.items()}


class Overloaded(Exception):
    """The queue cannot take this request; the caller should retry after ``retry_after_s``."""

    def __init__(self, message: str, retry_after_s: float) -> None:
        super().__init__(message)
        self.retry_after_s = retry_after_s


class RenderFailed(Exception):
    """A request that validated could not be rendered: a server bug, logged and counted."""


class InvalidRequest(Exception):
    """Request number ``index`` of a batch failed full validation."""

    def __init__(self, index: int, error: ValidationError) -> None:
        super().__init__(str(error))
        self.index = index
        self.error = error


@dataclass(frozen=True)
class ServiceConfig:
    """The service's part of the settings; its defaults live in ``Settings`` alone."""

    max_batch_size: int
    max_wait_s: float
    max_concurrent_batches: int
    max_queue: int
    max_queue_per_client: int
    default_deadline_ms: int
    ttl_s: float
    ttl_jitter: float
    prompt_sharing: bool = True
    student: StudentConfig | None = None
    teacher_queue: int = 4096
    teacher_rate_per_s: float | None = None
    teacher_per_thousand: float | None = None
    min_confidence: float = 0.0
    """The gate (``hint_server.gate``) of every hint answered, unless a call names its own:
    below it a hint is neutral, reason unsure; 0 shows every hint."""


@dataclass(frozen=True)
class Readiness:
    ready: bool
    backend: str
    cache: str


@dataclass(frozen=True)
class _Lookup:
    index: int
    key: str
    spec: DomainSpec
    request: WireRequestBase
    deadline_ms: int


@dataclass
class _Cost:
    """One computation's model work, filled when the backend has answered."""

    done: bool = False
    prompt_tokens: int = 0
    completion_tokens: int = 0
    model_ms: float = 0.0


@dataclass(frozen=True)
class _Computation:
    key: str
    spec: DomainSpec
    model: HintRequestBase
    client: str
    cost: _Cost = field(default_factory=_Cost, compare=False)


def _encode(proposal: Proposal) -> bytes:
    return orjson.dumps(
        {
            "a": proposal.action,
            "n": proposal.action_name,
            "d": proposal.distribution,
            "c": proposal.confidence,
        }
    )


def _cached_hint(raw: bytes, latency_ms: float, spec: DomainSpec) -> Hint:
    entry = orjson.loads(raw)
    # Plain construction: pydantic's validator (Rust) beats model_construct (Python) here.
    return Hint(
        action=entry["a"],
        action_name=entry["n"],
        proposal=spec.structure(entry["a"]) if spec.structure else None,
        distribution=entry["d"],
        confidence=entry["c"],
        available=True,
        source=HintSource.cache,
        latency_ms=latency_ms,
    )


def _encode_answer(answer: BackendAnswer) -> bytes:
    return orjson.dumps({"t": answer.text, "c": answer.candidates})


def _decoded_answer(raw: bytes) -> BackendAnswer:
    entry = orjson.loads(raw)
    return BackendAnswer(entry["t"], candidates=entry["c"])


def _shared(answer: BackendAnswer, item: BackendRequest) -> BackendAnswer:
    """Another state's answer to the same prompt, for ``item``'s state: its text, and the
    distribution of what each allowed answer means here (none without a scoring backend's
    candidates: an action distribution read for another state may not hold for this one)."""
    if answer.error is not None or answer.candidates is None:
        return BackendAnswer(answer.text, error=answer.error)
    distribution = action_distribution(item.domain, item.request, answer.candidates)
    return BackendAnswer(answer.text, distribution, candidates=answer.candidates)


def _proposed_hint(
    proposal: Proposal | StudentAnswer, source: HintSource, latency_ms: float, spec: DomainSpec
) -> Hint:
    """The available hint of a model's proposal or a student's answer."""
    return Hint(
        action=proposal.action,
        action_name=proposal.action_name,
        proposal=spec.structure(proposal.action) if spec.structure else None,
        distribution=proposal.distribution,
        confidence=proposal.confidence,
        available=True,
        source=source,
        latency_ms=latency_ms,
    )


def _student_hint(answer: StudentAnswer | None, latency_ms: float, spec: DomainSpec) -> Hint:
    if answer is None:
        return Hint.neutral(UnavailableReason.unsure, latency_ms)
    return _proposed_hint(answer, HintSource.student, latency_ms, spec)


class HintService:
    def __init__(
        self,
        backend: Backend,
        cache: HintCache,
        metrics: Metrics,
        config: ServiceConfig,
        hint_log: HintLog | None = None,
    ) -> None:
        self.backend = backend
        self.cache = cache
        self.metrics = metrics
        self.config = config
        self.hint_log = hint_log
        self._key_params: dict[str, Any] | None = None
        self._batcher: MicroBatcher[_Computation, Outcome] = MicroBatcher(
            self._compute,
            max_batch_size=config.max_batch_size,
            max_wait_s=config.max_wait_s,
            max_queue=config.max_queue,
            max_concurrent=config.max_concurrent_batches,
            max_per_lane=config.max_queue_per_client,
            on_depth=metrics.queue_depth.set,
        )
        self._inflight: dict[str, asyncio.Future[Outcome]] = {}
        # Entries computed and not yet in the cache: lookups read them while the write runs.
        self._unwritten: dict[str, bytes] = {}
        self._writes: set[asyncio.Task[None]] = set()
        self._rng = random.Random()
        self._backend_start: asyncio.Task[None] | None = None
        self._backend_failed: BaseException | None = None
        self.teacher: TeacherQueue[Lesson] = TeacherQueue(
            config.teacher_queue, config.teacher_rate_per_s, config.teacher_per_thousand
        )
        self.tutor = (
            None
            if config.student is None
            else Tutor(
                config.student,
                self.teacher,
                self,
                metrics,
                max_batch_size=config.max_batch_size,
                max_wait_s=config.max_wait_s,
            )
        )
        self.students: Students | None = None if self.tutor is None else self.tutor.students
        self.answered = 0
        """Hints answered since the start, every source: the teacher's per-1,000 budget."""
        self.model_prompts = 0
        """Prompts the backend computed (prompt-level hits and duplicates not counted)."""
        self.prompt_hits = 0
        """States answered from another state's model call of the same prompt."""
        self.prompt_misses = 0

    # Lifecycle ---------------------------------------------------------------------------

    async def start(self) -> None:
        """Start batching now; load the backend in the background (``/readyz`` tells when)."""
        self._batcher.start()
        self._backend_start = asyncio.create_task(self._start_backend(), name="backend-start")
        if self.tutor is not None:
            self.tutor.start()

    async def _start_backend(self) -> None:
        try:
            await self.backend.start()
        except Exception as exc:
            self._backend_failed = exc
            log.exception("backend failed to start")
        else:
            log.info("backend ready", extra={"model_id": self.backend.model_id})

    async def backend_started(self) -> None:
        """Wait until the backend has loaded (or failed to)."""
        if self._backend_start is not None:
            await asyncio.shield(self._backend_start)

    async def backend_ready(self) -> bool:
        """Wait until the backend has loaded; False when it failed to."""
        await self.backend_started()
        return self._backend_failed is None

    async def stop(self, drain_timeout_s: float) -> None:
        """Answer everything accepted (within the timeout), then release the backend."""
        started = time.monotonic()
        if self.tutor is not None:
            await self.tutor.stop_teaching()
        await self._batcher.stop(drain_timeout_s)
        if self.tutor is not None:
            await self.tutor.stop(drain_timeout_s)
        if self._writes:
            remaining = max(0.0, drain_timeout_s - (time.monotonic() - started))
            await asyncio.wait(list(self._writes), timeout=remaining)
        if self._backend_start is not None and not self._backend_start.done():
            self._backend_start.cancel()
        await self.backend.close()
        await self.cache.close()
        if self.hint_log is not None:
            self.hint_log.close()

    async def readiness(self) -> Readiness:
        if self._backend_failed is not None:
            backend = "failed"
        else:
            backend = "ready" if self.backend.ready else "loading"
        cache = await self.cache.health()
        return Readiness(ready=backend == "ready", backend=backend, cache=cache)

    def key_params(self) -> dict[str, Any]:
        """What the cache key is made of besides the request, and its short ``id``: a client
        keeping its own near cache keys it the same way and empties it when ``id`` changes."""
        model, decoding = self.backend.model_id, dict(self.backend.decoding)
        known = self._key_params
        # Every /v1/hints answer names the id: hash the parameters once while they hold.
        if known is None or known["model"] != model or known["decoding"] != decoding:
            known = {"model": model, "decoding": decoding, "templates": _TEMPLATE_VERSIONS}
            known["id"] = hashlib.blake2b(canonical_json(known), digest_size=8).hexdigest()
            self._key_params = known
        return known

    # Requests ----------------------------------------------------------------------------

    def key_for(self, request: WireRequestBase | HintRequestBase) -> str:
        spec = (
            _SPEC_BY_WIRE[type(request)]
            if isinstance(request, WireRequestBase)
            else DOMAINS[request.domain]
        )
        return cache_key(
            request,
            model_id=self.backend.model_id,
            template_version=_TEMPLATE_VERSIONS[spec.name],
            decoding=self.backend.decoding,
        )

    def prompt_for(self, request: HintRequestBase) -> tuple[RenderedPrompt, str]:
        """The prompt and cache key of a validated request; ``RenderFailed`` when it cannot
        be rendered."""
        spec = DOMAINS[request.domain]
        key = self.key_for(request)
        prompt = self._prompt(_Computation(key, spec, request, ANONYMOUS))
        if isinstance(prompt, UnavailableReason):
            raise RenderFailed(f"could not render the prompt of this {spec.name} request")
        return prompt, key

    async def hints(
        self,
        requests: Sequence[WireRequestBase | HintRequestBase],
        client: str = ANONYMOUS,
        min_confidence: float | None = None,
    ) -> list[Hint]:
        """One hint per request, in order; pydantic requests are accepted for in-process use.

        ``client`` names the caller: its misses queue in its own lane, served in turn with
        the other clients' and capped at ``max_queue_per_client``. ``min_confidence`` is the
        caller's gate (``hint_server.gate``) for these hints; None: the server's
        (``ServiceConfig.min_confidence``). Raises ``InvalidRequest``
        when a state that missed the cache fails validation, and ``Overloaded`` when the
        queue (or the client's share of it) cannot take the misses and the batch has no hit
        to answer (with hits, the misses are answered ``overloaded``); neither leaves work
        behind.
        """
        hints, _ = await self.hints_with_usage(requests, client, min_confidence)
        return hints

    async def hints_with_usage(
        self,
        requests: Sequence[WireRequestBase | HintRequestBase],
        client: str = ANONYMOUS,
        min_confidence: float | None = None,
    ) -> tuple[list[Hint], Usage | None]:
        """``hints``, and the model work that this call started and saw finish in time
        (None when it started none)."""
        started = time.perf_counter()
        lookups = [self._lookup(i, request) for i, request in enumerate(requests)]
        unique = list(dict.fromkeys(lookup.key for lookup in lookups))
        cached = dict(zip(unique, await self.cache.get_many(unique), strict=True))
        for key, raw in cached.items():
            if raw is None:
                cached[key] = self._unwritten.get(key)
        hits = sum(1 for raw in cached.values() if raw is not None)
        self.metrics.cache.labels("hit").inc(hits)
        self.metrics.cache.labels("miss").inc(len(unique) - hits)

        misses = [lookup for lookup in lookups if cached[lookup.key] is None]
        taught: dict[str, StudentAnswer | None] = {}
        if self.tutor is not None and misses:
            lessons = self._lessons(misses)
            # A state whose prompt the model answered already gets that answer, as the
            # batcher's prompt level would give it; the student answers the others.
            shared = await self._answered_prompts(lessons)
            cached |= shared
            taught = self.tutor.answer([lesson for lesson in lessons if lesson.key not in shared])
            misses = [m for m in misses if m.key not in shared and m.key not in taught]
        new = self._validate(misses, client)
        # While the model loads, hits are served; misses answer at once instead of queueing.
        ready = self.backend.ready
        futures = self._join_or_start(lookups, misses, new, client) if misses and ready else {}
        in_time = await self._wait(misses, futures, started) if futures else {}

        hints = []
        latency_ms = (time.perf_counter() - started) * 1000
        for lookup in lookups:
            raw = cached[lookup.key]
            if raw is not None:
                hints.append(_cached_hint(raw, latency_ms, lookup.spec))
            elif lookup.key in taught:
                hints.append(_student_hint(taught[lookup.key], latency_ms, lookup.spec))
            elif not ready:
                hints.append(Hint.neutral(UnavailableReason.not_ready, latency_ms))
            elif lookup.key not in futures:
                hints.append(Hint.neutral(UnavailableReason.overloaded, latency_ms))
            else:
                hints.append(
                    self._hint_of(futures[lookup.key], in_time[id(lookup)], latency_ms, lookup.spec)
                )
        hints = self._gate(hints, min_confidence)
        self._count(hints, client)
        self.answered += len(hints)
        return hints, self._usage(new.values())

    def _gate(self, hints: list[Hint], min_confidence: float | None) -> list[Hint]:
        """Every hint through the gate at the caller's threshold (the server's when None),
        after the cache: the cached proposal stays whole, for a caller with another one."""
        threshold = self.config.min_confidence if min_confidence is None else min_confidence
        if threshold <= 0:
            return hints
        out = [gated(h, threshold) for h in hints]
        shut = Counter(h.source for h, g in zip(hints, out, strict=True) if g is not h)
        for source, n in shut.items():
            self.metrics.gated.labels(source.value).inc(n)
        return out

    def _usage(self, computations: Iterable[_Computation]) -> Usage | None:
        costs = [c.cost for c in computations if c.cost.done]
        if not costs:
            return None
        prompt = sum(c.prompt_tokens for c in costs)
        completion = sum(c.completion_tokens for c in costs)
        return Usage(
            model=self.backend.model_id,
            prompts=len(costs),
            prompt_tokens=prompt,
            completion_tokens=completion,
            total_tokens=prompt + completion,
            model_ms=round(sum(c.model_ms for c in costs), 3),
        )

    def _count(self, hints: list[Hint], client: str) -> None:
        # One increment per label, not per hint: labels() is the costly part.
        label = self.metrics.client_label(client)
        for source, n in Counter(h.source for h in hints).items():
            self.metrics.hints.labels(source.value).inc(n)
            self.metrics.client_hints.labels(label, source.value).inc(n)
        for reason, n in Counter(h.reason for h in hints if h.reason is not None).items():
            self.metrics.fallbacks.labels(reason.value).inc(n)

    def _lookup(self, index: int, request: WireRequestBase | HintRequestBase) -> _Lookup:
        wire = request if isinstance(request, WireRequestBase) else to_wire(request)
        deadline_ms = wire.deadline_ms or self.config.default_deadline_ms
        return _Lookup(index, self.key_for(wire), _SPEC_BY_WIRE[type(wire)], wire, deadline_ms)

    def _validate(self, misses: list[_Lookup], client: str) -> dict[str, _Computation]:
        """Full validation of each state that no computation in flight already covers."""
        new: dict[str, _Computation] = {}
        for lookup in misses:
            if lookup.key in self._inflight or lookup.key in new:
                continue
            try:
                model = lookup.spec.request_model.model_validate_json(
                    msgspec.json.encode(lookup.request)
                )
            except ValidationError as exc:
                raise InvalidRequest(lookup.index, exc) from None
            new[lookup.key] = _Computation(lookup.key, lookup.spec, model, client)
        return new

    def _join_or_start(
        self,
        lookups: list[_Lookup],
        misses: list[_Lookup],
        new: dict[str, _Computation],
        client: str,
    ) -> dict[str, asyncio.Future[Outcome]]:
        """The future of each miss that joins or starts a computation; a miss left out is
        one the queue could not take."""
        if len(new) > self._batcher.free(client):
            self.metrics.shed.inc()
            self.metrics.client_shed.labels(self.metrics.client_label(client)).inc()
            joined = {m.key: self._inflight[m.key] for m in misses if m.key in self._inflight}
            if len(misses) == len(lookups) and not joined:
                raise Overloaded(self._overload_message(len(new), client), retry_after_s=1.0)
            # Nothing is queued: the hits are answered, and the states already in flight.
            self.metrics.singleflight.inc(len(joined))
            return joined
        for computation in new.values():
            try:
                future = self._batcher.submit(computation, lane=client)
            except BatcherClosed as exc:
                raise Overloaded("the server is shutting down", retry_after_s=1.0) from exc
            self._inflight[computation.key] = future
            future.add_done_callback(self._finished(computation.key))
        futures = {lookup.key: self._inflight[lookup.key] for lookup in misses}
        self.metrics.singleflight.inc(len(futures) - len(new))
        return futures

    def _overload_message(self, adds: int, client: str) -> str:
        mine, total = self._batcher.lane_depth(client), self._batcher.depth
        if self._batcher.max_queue - total >= adds:
            return (
                f"client {client!r} has {mine} prompts queued, this request adds {adds} "
                f"(max_queue_per_client={self._batcher.max_per_lane})"
            )
        limit = self._batcher.max_queue
        return f"{total} prompts queued, this request adds {adds} (max_queue={limit})"

    def _finished(self, key: str) -> Callable[[asyncio.Future[Outcome]], None]:
        def done(future: asyncio.Future[Outcome]) -> None:
            if self._inflight.get(key) is future:
                del self._inflight[key]
            if not future.cancelled():
                future.exception()  # retrieved here: a waiter may have gone at its deadline

        return done

    async def _wait(
        self,
        misses: list[_Lookup],
        futures: dict[str, asyncio.Future[Outcome]],
        started: float,
    ) -> dict[int, bool]:
        """For each missing lookup with a computation, whether it finished before its
        deadline."""
        by_deadline: dict[int, list[_Lookup]] = {}
        for lookup in (m for m in misses if m.key in futures):
            by_deadline.setdefault(lookup.deadline_ms, []).append(lookup)
        in_time: dict[int, bool] = {}
        for deadline_ms in sorted(by_deadline):
            waiting = [f for f in futures.values() if not f.done()]
            remaining = deadline_ms / 1000 - (time.perf_counter() - started)
            if waiting and remaining > 0:
                # asyncio.wait never cancels: late computations go on and fill the cache.
                await asyncio.wait(waiting, timeout=remaining)
            for lookup in by_deadline[deadline_ms]:
                in_time[id(lookup)] = futures[lookup.key].done()
        return in_time

    def _hint_of(
        self, future: asyncio.Future[Outcome], in_time: bool, latency_ms: float, spec: DomainSpec
    ) -> Hint:
        if not in_time:
            return Hint.neutral(UnavailableReason.timeout, latency_ms)
        if future.exception() is not None:
            return Hint.neutral(UnavailableReason.backend_error, latency_ms)
        outcome = future.result()
        if isinstance(outcome, UnavailableReason):
            return Hint.neutral(outcome, latency_ms)
        return _proposed_hint(outcome, self.backend.source, latency_ms, spec)

    # The student and its teacher (hint_server.tutoring) -----------------------------------

    def _lessons(self, misses: list[_Lookup]) -> list[Lesson]:
        """Each missing state once, validated in full, for the student."""
        lessons: dict[str, Lesson] = {}
        for lookup in misses:
            if lookup.key in lessons:
                continue
            try:
                model = lookup.spec.request_model.model_validate_json(
                    msgspec.json.encode(lookup.request)
                )
            except ValidationError as exc:
                raise InvalidRequest(lookup.index, exc) from None
            lessons[lookup.key] = Lesson(lookup.key, lookup.spec, model)
        return list(lessons.values())

    async def _answered_prompts(self, lessons: list[Lesson]) -> dict[str, bytes | None]:
        """The cache entry of each lesson whose prompt the prompt level of the cache has an
        answer to that is an action for the lesson's state; the answers teach the student
        as the model's do."""
        if not (self.config.prompt_sharing and self.backend.needs_prompt) or not lessons:
            return {}
        prompts: dict[str, tuple[Lesson, RenderedPrompt]] = {}
        for lesson in lessons:
            prompt = self._prompt(_Computation(lesson.key, lesson.spec, lesson.model, TEACHER))
            if not isinstance(prompt, UnavailableReason):
                prompts[lesson.key] = (lesson, prompt)
        keys = {key: self._prompt_key(prompt) for key, (_, prompt) in prompts.items()}
        unique = list(dict.fromkeys(keys.values()))
        stored = dict(zip(unique, await self.cache.get_many(unique), strict=True))
        entries: dict[str, tuple[bytes, float]] = {}
        labelled: list[tuple[str, HintRequestBase, Proposal]] = []
        for key, (lesson, prompt) in prompts.items():
            raw = stored[keys[key]] or self._unwritten.get(keys[key])
            if raw is None:
                continue
            item = BackendRequest(lesson.model, lesson.spec, prompt)
            proposal = parse_answer(lesson.spec, lesson.model, _shared(_decoded_answer(raw), item))
            if proposal is None:
                continue
            entries[key] = (_encode(proposal), self._ttl())
            labelled.append((key, lesson.model, proposal))
        self.prompt_hits += len(entries)
        self.metrics.prompt_cache.labels("hit").inc(len(entries))
        self._write_behind(entries)
        if self.tutor is not None:
            self.tutor.learn(labelled)
        return {key: value for key, (value, _) in entries.items()}

    def answered_already(self, key: str) -> bool:
        return key in self._inflight or key in self._unwritten

    def submit_lesson(self, lesson: Lesson) -> asyncio.Future[Outcome]:
        computation = _Computation(lesson.key, lesson.spec, lesson.model, TEACHER)
        future = self._batcher.submit(computation, lane=TEACHER)
        self._inflight[computation.key] = future
        future.add_done_callback(self._finished(computation.key))
        return future

    def _charge_teacher(self, computation: _Computation, *, sent: bool) -> None:
        """Settle a teacher's state with its budget: a call when the model computed it."""
        if computation.client == TEACHER and self.tutor is not None:
            self.tutor.settle(sent=sent)

    def student_status(self) -> dict[str, Any]:
        """What ``GET /v1/student`` answers."""
        return {
            "enabled": self.students is not None,
            "students": [s.describe() for s in self.students.all()] if self.students else [],
            "teacher": self.teacher.status(),
            "prompt_cache": {"hits": self.prompt_hits, "misses": self.prompt_misses},
            "model_prompts": self.model_prompts,
        }

    # The batch, in the batcher's worker ----------------------------------------------------

    def _prompt(self, computation: _Computation) -> RenderedPrompt | UnavailableReason:
        """The rendered prompt, or ``backend_error`` when this (valid) request cannot be
        rendered: a server bug that costs this request its hint and no other's."""
        try:
            return render(computation.spec, computation.model)
        except Exception:
            self.metrics.render_errors.inc()
            log.exception(
                "prompt rendering failed",
                extra={"domain": computation.spec.name, "client_id": computation.client},
            )
            return UnavailableReason.backend_error

    async def _compute(self, computations: list[_Computation]) -> list[Outcome]:
        outcomes: list[Outcome | None] = [None] * len(computations)
        batch: list[BackendRequest] = []
        asked: list[int] = []
        for i, computation in enumerate(computations):
            prompt = self._prompt(computation) if self.backend.needs_prompt else None
            if isinstance(prompt, UnavailableReason):
                outcomes[i] = prompt
                self._charge_teacher(computation, sent=False)
                continue
            batch.append(BackendRequest(computation.model, computation.spec, prompt))
            asked.append(i)
        if batch:
            answered = await self._propose([computations[i] for i in asked], batch)
            for i, outcome in zip(asked, answered, strict=True):
                outcomes[i] = outcome
        return [o if o is not None else UnavailableReason.backend_error for o in outcomes]

    async def _propose(
        self, computations: list[_Computation], batch: list[BackendRequest]
    ) -> list[Outcome]:
        """The backend's answers to ``batch`` (one per computation), parsed and cached."""
        self.metrics.batch_size.observe(len(batch))
        started = time.perf_counter()
        try:
            answers, computed, fresh = await self._answers(batch)
        except Exception:
            self.metrics.backend_errors.inc()
            log.exception("backend call failed", extra={"batch_size": len(batch)})
            for computation in computations:  # the model was called, and failed
                self._charge_teacher(computation, sent=True)
            return [UnavailableReason.backend_error] * len(batch)
        finally:
            self.metrics.backend_latency.observe(time.perf_counter() - started)
        for computation, own in zip(computations, computed, strict=True):
            # Answered by another state's call of the same prompt: no call of its own.
            self._charge_teacher(computation, sent=own)
        self._cost(computations, batch, answers, computed, time.perf_counter() - started)

        outcomes: list[Outcome] = []
        to_cache: dict[str, tuple[bytes, float]] = {}
        labelled: list[tuple[str, HintRequestBase, Proposal]] = []
        for computation, answer in zip(computations, answers, strict=True):
            if answer.error is not None:
                self.metrics.backend_errors.inc()
                log.warning(
                    "backend prompt failed",
                    extra={"error": answer.error[:200], "client_id": computation.client},
                )
                outcomes.append(UnavailableReason.backend_error)
                continue
            proposal = parse_answer(computation.spec, computation.model, answer)
            self._log_answer(computation, answer, proposal)
            if proposal is None:
                self.metrics.invalid_outputs.inc()
                log.warning(
                    "backend answer is not an allowed action",
                    extra={
                        "domain": computation.spec.name,
                        "answer": answer.text[:200],
                        "client_id": computation.client,
                    },
                )
                outcomes.append(UnavailableReason.invalid_output)
                continue
            outcomes.append(proposal)
            labelled.append((computation.key, computation.model, proposal))
            to_cache[computation.key] = (_encode(proposal), self._ttl())
        # A prompt's answer is kept only where it was an action for the state that asked it,
        # as a state's is: a malformed answer may be sampled right on the next call.
        for prompt_key, i in fresh.items():
            if isinstance(outcomes[i], Proposal):
                to_cache[prompt_key] = (_encode_answer(answers[i]), self._ttl())
        self._write_behind(to_cache)
        if self.tutor is not None:
            self.tutor.learn(labelled)
        return outcomes

    async def _answers(
        self, batch: list[BackendRequest]
    ) -> tuple[list[BackendAnswer], list[bool], dict[str, int]]:
        """One answer per prompt; whether the backend computed it for this very request; and
        the prompt-level key of each newly computed answer, with its index.

        With prompt sharing, a prompt answered before (the prompt level of the cache) or
        twice in this batch is computed once; the others get its answer, read for their own
        state (a scoring backend's distribution depends on what each answer means there).
        """
        sharing = self.config.prompt_sharing and all(item.prompt for item in batch)
        if not sharing:
            return await self._call_backend(batch), [True] * len(batch), {}
        keys = [self._prompt_key(item.prompt) for item in batch if item.prompt is not None]
        unique = list(dict.fromkeys(keys))
        stored = dict(zip(unique, await self.cache.get_many(unique), strict=True))
        for key, raw in stored.items():
            if raw is None:
                stored[key] = self._unwritten.get(key)
        first: dict[str, int] = {}
        for i, key in enumerate(keys):
            if stored[key] is None:
                first.setdefault(key, i)
        fresh = await self._call_backend([batch[i] for i in first.values()]) if first else []
        computed_answer = dict(zip(first, fresh, strict=True))
        answers: list[BackendAnswer] = []
        computed: list[bool] = []
        for i, (item, key) in enumerate(zip(batch, keys, strict=True)):
            if key in computed_answer:
                answer = computed_answer[key]
                own = first[key] == i
            else:
                raw = stored[key]
                assert raw is not None
                answer, own = _decoded_answer(raw), False
            answers.append(answer if own else _shared(answer, item))
            computed.append(own)
        hits = len(batch) - len(first)
        self.prompt_hits += hits
        self.prompt_misses += len(first)
        self.metrics.prompt_cache.labels("hit").inc(hits)
        self.metrics.prompt_cache.labels("miss").inc(len(first))
        fresh_keys = {key: i for key, i in first.items() if computed_answer[key].error is None}
        return answers, computed, fresh_keys

    async def _call_backend(self, batch: list[BackendRequest]) -> list[BackendAnswer]:
        answers = list(await self.backend.propose(batch))
        if len(answers) != len(batch):
            raise RuntimeError(f"{len(answers)} answers for {len(batch)} prompts")
        self.model_prompts += len(batch)
        self.metrics.model_prompts.inc(len(batch))
        return answers

    def _prompt_key(self, prompt: RenderedPrompt) -> str:
        identity = {
            "prompt": prompt.text,
            "answers": list(prompt.allowed_answers),
            "model": self.backend.model_id,
            "decoding": dict(self.backend.decoding),
        }
        digest = hashlib.blake2b(canonical_json(identity), digest_size=16).hexdigest()
        return PROMPT_PREFIX + digest

    def _write_behind(self, entries: dict[str, tuple[bytes, float]]) -> None:
        """Write ``entries`` to the cache after the batch's futures are answered (the batcher
        answers them when ``_compute`` returns); lookups read them from memory meanwhile."""
        if not entries:
            return
        self._unwritten.update((key, value) for key, (value, _) in entries.items())
        task = asyncio.create_task(self._write(entries), name="cache-write")
        self._writes.add(task)
        task.add_done_callback(self._writes.discard)

    async def _write(self, entries: dict[str, tuple[bytes, float]]) -> None:
        try:
            await self.cache.set_many(entries)
        except Exception:
            log.exception("cache write failed", extra={"entries": len(entries)})
        finally:
            for key, (value, _) in entries.items():
                if self._unwritten.get(key) is value:
                    del self._unwritten[key]

    def _log_answer(
        self, computation: _Computation, answer: BackendAnswer, proposal: Proposal | None
    ) -> None:
        if self.hint_log is None:
            return
        try:
            self.hint_log.write(
                computation.model,
                model_id=self.backend.model_id,
                template_version=_TEMPLATE_VERSIONS[computation.spec.name],
                answer=answer.text,
                action=proposal.action_name if proposal is not None else None,
                distribution=proposal.distribution if proposal is not None else None,
            )
        except OSError:
            # A full disk must not cost a hint: the log is a record, not the service.
            log.exception("hint log write failed", extra={"path": str(self.hint_log.path)})

    def _cost(
        self,
        computations: list[_Computation],
        batch: list[BackendRequest],
        answers: Sequence[BackendAnswer],
        computed: Sequence[bool],
        seconds: float,
    ) -> None:
        """Each computation's share of the batch's model time and its tokens, counted per
        client; a state answered by another's call of the same prompt cost nothing."""
        share_ms = seconds * 1000 / max(1, sum(computed))
        count = self.backend.count_tokens
        for computation, item, answer, own in zip(
            computations, batch, answers, computed, strict=True
        ):
            cost = computation.cost
            cost.done = True
            if not own:
                continue
            cost.prompt_tokens = (count(item.prompt.text) or 0) if item.prompt else 0
            cost.completion_tokens = (count(answer.text) or 0) if answer.text else 0
            cost.model_ms = share_ms
            label = self.metrics.client_label(computation.client)
            self.metrics.client_tokens.labels(label, "prompt").inc(cost.prompt_tokens)
            self.metrics.client_tokens.labels(label, "completion").inc(cost.completion_tokens)
            self.metrics.client_model_seconds.labels(label).inc(share_ms / 1000)

    def _ttl(self) -> float:
        # Jitter spreads the expiry of entries written together (no thundering herd).
        return self.config.ttl_s * (1 - self.config.ttl_jitter * self._rng.random())
