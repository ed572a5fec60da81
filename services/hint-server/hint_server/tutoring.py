"""The student and its teacher, beside the request path (``ServiceConfig.student``).

A miss the student answers, or is unsure of, becomes a lesson: its state joins the
teacher's queue (``hint_server.teacher``), from which the model's calls go in the
background, newest first, within the budget, in the batcher's own ``TEACHER`` lane; every
valid model answer trains the student that reads its state, in a thread, one round at a
time. The service (``hint_server.service``) hands the tutor the misses, the model's
answers and, for the budget, whether the model computed each lesson; the tutor asks the
service (a ``Classroom``) to submit a lesson and whether its state is answered already.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Iterable, Sequence
from typing import Any, NamedTuple, Protocol

from hint_server.batcher import BatcherClosed, QueueFull
from hint_server.domains import server_domain
from hint_server.domains.base import ServerDomain
from hint_server.metrics import Metrics
from hint_server.parsing import Proposal
from hint_server.student import Student, StudentAnswer, StudentConfig, Students
from hint_server.teacher import TeacherQueue
from hintrl_schemas import DOMAINS, DomainSpec
from hintrl_schemas.base import HintRequestBase

log = logging.getLogger(__name__)

TEACHER = "teacher"
"""The batcher's lane of the student's background model calls (taken in turn with the
clients' lanes, so that a client waiting on the model is not starved by them)."""


class Lesson(NamedTuple):
    """A state the model is to label for the student: its cache key and validated request."""

    key: str
    spec: DomainSpec
    model: HintRequestBase


class _StudentInput(NamedTuple):
    key: str
    features: Any
    """The domain's ``student_features`` (a numpy vector)."""
    mask: Sequence[bool] | None


class Classroom(Protocol):
    """What the tutor needs of the service."""

    answered: int
    """Hints answered since the start, every source: the teacher's per-1,000 budget."""

    def key_params(self) -> dict[str, Any]: ...

    def answered_already(self, key: str) -> bool:
        """Whether the state is in flight, or computed and being written to the cache."""
        ...

    def submit_lesson(self, lesson: Lesson) -> asyncio.Future[Any]:
        """Queue the lesson's model call in the ``TEACHER`` lane; ``QueueFull`` or
        ``BatcherClosed`` as the batcher raises them."""
        ...

    async def backend_ready(self) -> bool:
        """Wait until the backend has loaded; False when it failed to."""
        ...


def has_student(spec: DomainSpec) -> bool:
    """Whether the domain's states have student features (a student can read them)."""
    return type(server_domain(spec.name)).student_features is not ServerDomain.student_features


class Tutor:
    def __init__(
        self,
        config: StudentConfig,
        teacher: TeacherQueue[Lesson],
        classroom: Classroom,
        metrics: Metrics,
        *,
        max_batch_size: int,
        max_wait_s: float,
    ) -> None:
        self.students = Students(config)
        self.teacher = teacher
        self.classroom = classroom
        self.metrics = metrics
        self.max_wait_s = max_wait_s
        self._wake = asyncio.Event()
        # At most one batch of the teacher's calls waits in the batcher at a time, so that
        # the newest states are the ones sent (the queue orders them, the batcher would not).
        self._slots = asyncio.Semaphore(max_batch_size)
        self._teaching: asyncio.Task[None] | None = None
        # Students training now, and whether labels came for another round meanwhile.
        self._training: dict[Student, bool] = {}
        self._training_tasks: set[asyncio.Task[None]] = set()

    # Lifecycle ---------------------------------------------------------------------------

    def start(self) -> None:
        self._teaching = asyncio.create_task(self._teach(), name="teacher")

    async def stop_teaching(self) -> None:
        """No more lessons sent (the batcher drains those it has)."""
        if self._teaching is not None:
            self._teaching.cancel()
            await asyncio.gather(self._teaching, return_exceptions=True)

    async def stop(self, timeout_s: float) -> None:
        """After the batcher has drained: the training rounds finish (within the timeout),
        then the students are saved. A round still running past it keeps the optimiser,
        so the save waits for no thread that could step it."""
        if self._training_tasks:
            await asyncio.wait(list(self._training_tasks), timeout=timeout_s)
        self.students.save()

    # The request path ----------------------------------------------------------------------

    def answer(self, lessons: Sequence[Lesson]) -> dict[str, StudentAnswer | None]:
        """The student's answer (None: unsure) to each lesson's state, each queued for the
        model unless it is answered already; states without a student are left out."""
        asked = {lesson.key: lesson for lesson in lessons if has_student(lesson.spec)}
        answers: dict[str, StudentAnswer | None] = {}
        groups = self._by_student((key, lesson.model) for key, lesson in asked.items())
        for student, inputs in groups.items():
            replies = student.answer([i.features for i in inputs], [i.mask for i in inputs])
            answers.update(zip((i.key for i in inputs), replies, strict=True))
        for key, lesson in asked.items():
            if not self.classroom.answered_already(key):
                self.teacher.offer(key, lesson)
        if asked:
            self._wake.set()
            self.metrics.teacher_queue.set(len(self.teacher))
        return answers

    def _by_student(
        self, requests: Iterable[tuple[str, HintRequestBase]]
    ) -> dict[Student, list[_StudentInput]]:
        """Each (key, request)'s student input, grouped by the student that reads it."""
        key_params = self.classroom.key_params()
        groups: dict[Student, list[_StudentInput]] = {}
        for key, request in requests:
            domain = server_domain(request.domain)
            features = domain.student_features(request)
            if features is None:
                continue
            student = self.students.for_request(
                DOMAINS[request.domain], request, key_params, features.size
            )
            groups.setdefault(student, []).append(
                _StudentInput(key, features, domain.student_mask(request))
            )
        return groups

    # The model's answers -------------------------------------------------------------------

    def learn(self, labelled: list[tuple[str, HintRequestBase, Proposal]]) -> None:
        """Train the students on the model's valid answers (the cache's own entries)."""
        if not labelled:
            return
        action = {key: proposal.action for key, _, proposal in labelled}
        for student, inputs in self._by_student((k, r) for k, r, _ in labelled).items():
            agreed = student.observe(
                [i.features for i in inputs],
                [i.mask for i in inputs],
                [action[i.key] for i in inputs],
            )
            self._train_soon(student)
            self.metrics.student_labels.inc(len(inputs))
            self.metrics.student_agreed.inc(agreed)
            recent = student.recent_agreement
            if recent is not None:
                self.metrics.student_recent_agreement.labels(student.id).set(recent)

    def settle(self, *, sent: bool) -> None:
        """A lesson's end, for the budget: a call when the model computed it."""
        self.teacher.settle(sent=sent)
        if sent:
            self.metrics.teacher_calls.inc()

    def _train_soon(self, student: Student) -> None:
        """Train ``student`` in a thread unless it is training already (labels that come
        meanwhile are in its next round)."""
        if student in self._training:
            self._training[student] = True
            return
        self._training[student] = False
        task = asyncio.create_task(self._train(student), name="student-train")
        self._training_tasks.add(task)
        task.add_done_callback(self._training_tasks.discard)

    async def _train(self, student: Student) -> None:
        try:
            while True:
                await asyncio.to_thread(student.train_round)
                student.publish()
                if not self._training[student]:
                    break
                self._training[student] = False
        except Exception:
            log.exception("student training failed", extra={"student": student.id})
        finally:
            del self._training[student]

    # The teacher ---------------------------------------------------------------------------

    async def _teach(self) -> None:
        """Send the teacher's queue to the model, newest first, within its budget."""
        if not await self.classroom.backend_ready():
            return
        while True:
            if not len(self.teacher):
                await self._wake.wait()
                self._wake.clear()
                continue
            await self._slots.acquire()
            lesson = self.teacher.take(time.monotonic(), self.classroom.answered)
            if lesson is None:
                self._slots.release()
                self.metrics.teacher_queue.set(len(self.teacher))
                # Held back by the budget: by the rate until its next token, by the share
                # until more hints are answered.
                wait = self.teacher.wait_s() or 1.0
                self._wake.clear()
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(self._wake.wait(), timeout=wait)
                continue
            if self.classroom.answered_already(lesson.key):
                self.teacher.settle(sent=False)  # answered another way: no model call
                self._slots.release()
                continue
            try:
                future = self.classroom.submit_lesson(lesson)
            except QueueFull:
                # The clients' own misses fill the queue: they come first.
                self.teacher.offer(lesson.key, lesson)
                self.teacher.settle(sent=False)
                self._slots.release()
                await asyncio.sleep(self.max_wait_s or 0.01)
                continue
            except BatcherClosed:
                self.teacher.settle(sent=False)
                self._slots.release()
                return
            future.add_done_callback(lambda _: self._slots.release())
            self.metrics.teacher_queue.set(len(self.teacher))
