"""The student hinter (issue 28): a miss answered at once, the model teaching it in the
background, its budget, prompt-level sharing, persistence, and the agreement counted
before a label trains it."""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncIterator, Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
from pydantic import TypeAdapter

from hint_server.app import service_config
from hint_server.cache import MemoryCache
from hint_server.domains import server_domain
from hint_server.metrics import Metrics
from hint_server.service import HintService
from hint_server.settings import Settings
from hint_server.student import Student, StudentConfig, Students
from hint_server.teacher import TeacherQueue
from hintrl_schemas import DOMAINS, HintRequest, HintSource, UnavailableReason
from tests.helpers import RecordingBackend, distinct_requests, minigrid_request

pytest.importorskip("torch")

single = TypeAdapter(HintRequest)
RELATIVE = {"encoding": "relative", "prompting": "zero_shot", "abstraction": "instruction"}


def models(requests: list[dict[str, Any]]) -> list[HintRequest]:
    return [single.validate_python(r) for r in requests]


async def until(condition: Callable[[], bool], timeout_s: float = 10.0) -> None:
    """Wait for the service's background work to reach ``condition`` (or fail the test)."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    while not condition():
        assert loop.time() < deadline, "the background work did not get there in time"
        await asyncio.sleep(0.005)


@pytest.fixture
async def make_service() -> AsyncIterator[Callable[..., Any]]:
    services: list[HintService] = []

    async def factory(
        backend: RecordingBackend, student: StudentConfig | None = None, **config: Any
    ) -> HintService:
        settings = service_config(Settings())
        service = HintService(
            backend,
            MemoryCache(10_000),
            Metrics(),
            replace(settings, max_wait_s=0.005, student=student, **config),
        )
        await service.start()
        await service.backend_started()
        services.append(service)
        return service

    yield factory
    for service in services:
        await service.stop(1)


def eager(**changes: Any) -> StudentConfig:
    """A student that answers from its first label on, whatever its confidence."""
    return StudentConfig(**{"min_confidence": 0.0, "min_labels": 1, **changes})


async def test_a_miss_is_unsure_at_once_and_the_model_answers_it_in_the_background(
    make_service: Callable[..., Any],
) -> None:
    backend = RecordingBackend()
    service: HintService = await make_service(backend, StudentConfig(min_confidence=0.6))
    (request,) = models([minigrid_request()])
    (hint,) = await service.hints([request])
    assert not hint.available
    assert hint.reason is UnavailableReason.unsure
    # The teacher's call fills the cache and trains the student.
    await until(lambda: bool(service.students and service.students.all()[0].labels == 1))
    assert backend.prompts == 1
    (again,) = await service.hints([request])
    assert again.source is HintSource.cache
    assert again.action_name == "forward"


async def test_the_student_answers_a_miss_once_it_has_learnt(
    make_service: Callable[..., Any],
) -> None:
    backend = RecordingBackend()
    service: HintService = await make_service(backend, eager())
    seen, unseen = models(distinct_requests(40)[:30]), models(distinct_requests(40)[30:])
    await service.hints(seen)
    await until(lambda: service.teacher.calls == 30 and not service._inflight)
    (student,) = service.students.all()  # type: ignore[union-attr]
    assert student.labels == 30
    calls = backend.prompts
    hints = await service.hints(unseen)
    assert all(h.source is HintSource.student and h.available for h in hints)
    assert all(h.action_name in DOMAINS["minigrid"].actions for h in hints)
    assert all(h.distribution and abs(sum(h.distribution.values()) - 1) < 1e-3 for h in hints)
    # Answered at once: the model had not been asked about these states yet.
    assert backend.prompts == calls
    await until(lambda: student.labels == 40)


async def test_below_its_confidence_the_student_stays_silent(
    make_service: Callable[..., Any],
) -> None:
    service: HintService = await make_service(RecordingBackend(), eager(min_confidence=1.0))
    await service.hints(models(distinct_requests(5)))
    await until(lambda: service.teacher.calls == 5 and not service._inflight)
    hints = await service.hints(models(distinct_requests(8)[5:]))
    assert {h.reason for h in hints} == {UnavailableReason.unsure}


async def test_the_teacher_keeps_within_its_share_of_the_hints(
    make_service: Callable[..., Any],
) -> None:
    backend = RecordingBackend()
    service: HintService = await make_service(
        backend, StudentConfig(min_confidence=0.6), teacher_per_thousand=100.0
    )
    requests = models(distinct_requests(40))
    await service.hints(requests)
    # 40 hints answered allow 4 calls at 100 per 1,000 hints: the other 36 wait.
    await until(lambda: service.teacher.calls == 4 and service.teacher.over_budget > 0)
    await until(lambda: not service._inflight)
    assert backend.prompts == 4
    assert len(service.teacher) == 36
    # The newest states went first.
    sent = {service.key_for(r.request) for batch in backend.batches for r in batch}
    assert sent == {service.key_for(r) for r in requests[-4:]}


def test_the_teachers_rate_and_share_hold_calls_back() -> None:
    queue: TeacherQueue[str] = TeacherQueue(maxlen=100, rate_per_s=2.0, per_thousand=None)
    for key in "abcdef":
        queue.offer(key, key)
    taken = [queue.take(now=0.0, hints_answered=0) for _ in range(3)]
    assert taken == ["f", "e", None]
    assert queue.take(now=0.25, hints_answered=0) is None
    assert queue.take(now=0.5, hints_answered=0) == "d"
    share: TeacherQueue[str] = TeacherQueue(maxlen=100, rate_per_s=None, per_thousand=10.0)
    for key in "abc":
        share.offer(key, key)
    assert share.take(0.0, hints_answered=99) is None
    assert share.take(0.0, hints_answered=100) == "c"
    assert share.take(0.0, hints_answered=100) is None
    assert share.over_budget == 3  # states held back, each once: a, b and c


def test_a_full_teacher_queue_drops_its_oldest_states() -> None:
    queue: TeacherQueue[str] = TeacherQueue(maxlen=3, rate_per_s=None, per_thousand=None)
    for key in "abcde":
        queue.offer(key, key)
    assert queue.dropped == 2
    assert [queue.take(0.0, 0) for _ in range(4)] == ["e", "d", "c", None]


def _same_prompt(n: int) -> list[dict[str, Any]]:
    """``n`` states that differ only in which wall of the left edge is missing: the relative
    encoding, which names objects only, writes the same prompt for each."""
    out = []
    for i in range(n):
        request = minigrid_request(options=RELATIVE)
        image = json.loads(json.dumps(request["state"]["image"]))
        image[0][i + 1] = [1, 0, 0]
        request["state"] = {"image": image, "direction": request["state"]["direction"]}
        out.append(request)
    return out


async def test_prompt_identical_states_share_one_model_call(
    make_service: Callable[..., Any],
) -> None:
    backend = RecordingBackend(needs_prompt=True)
    service: HintService = await make_service(backend)
    first, later = models(_same_prompt(4)[:3]), models(_same_prompt(4)[3:])
    assert len({service.key_for(r) for r in [*first, *later]}) == 4
    hints = await service.hints(first)
    assert backend.prompts == 1
    assert all(h.available and h.source is HintSource.mock for h in hints)
    await until(lambda: not service._writes)
    (hint,) = await service.hints(later)
    assert backend.prompts == 1
    assert hint.available
    assert service.prompt_hits == 3
    assert service.prompt_misses == 1
    assert service.model_prompts == 1


async def test_without_prompt_sharing_every_state_is_its_own_call(
    make_service: Callable[..., Any],
) -> None:
    backend = RecordingBackend(needs_prompt=True)
    service: HintService = await make_service(backend, prompt_sharing=False)
    await service.hints(models(_same_prompt(3)))
    assert backend.prompts == 3
    assert service.prompt_hits == 0


def _student(size: int, **changes: Any) -> Student:
    config = StudentConfig(min_confidence=0.0, min_labels=1, **changes)
    return Student("s", DOMAINS["minigrid"], size, config)


def test_the_agreement_is_counted_before_the_label_trains_the_student() -> None:
    import numpy as np

    student = _student(4, buffer=1, steps_per_label_batch=300, lr=0.05)
    state = np.ones(4, dtype=np.float32)
    first = student.learn([state], [None], [0])
    assert student.answer([state], [None])[0].action == 0  # type: ignore[union-attr]
    # Its prediction was 0: the label 1 disagrees, though training on it makes the
    # student answer 1 afterwards.
    assert student.learn([state], [None], [1]) == 0
    assert student.answer([state], [None])[0].action == 1  # type: ignore[union-attr]
    assert student.learn([state], [None], [1]) == 1
    assert (student.labels, student.agreed) == (3, first + 1)
    assert student.recent_agreement == pytest.approx((first + 1) / 3)


def test_the_students_answers_keep_to_the_domains_mask() -> None:
    import numpy as np

    student = _student(4, steps_per_label_batch=200, lr=0.05)
    state = np.ones(4, dtype=np.float32)
    student.learn([state], [None], [2])
    mask = [True, True, False, True, True, True, True]
    answer = student.answer([state], [mask])[0]
    assert answer is not None
    assert answer.action != 2
    assert "forward" not in answer.distribution


async def test_a_student_survives_a_restart_and_a_new_model_starts_a_new_one(
    make_service: Callable[..., Any], tmp_path: Path
) -> None:
    config = eager(save_dir=tmp_path)
    service: HintService = await make_service(RecordingBackend(), config)
    await service.hints(models(distinct_requests(6)))
    await until(lambda: service.teacher.calls == 6 and not service._inflight)
    (trained,) = service.students.all()  # type: ignore[union-attr]
    await service.stop(1)
    assert (tmp_path / f"{trained.id}.pt").exists()

    again: HintService = await make_service(RecordingBackend(), config)
    (request,) = models(distinct_requests(7)[6:])
    (hint,) = await again.hints([request])
    assert hint.source is HintSource.student  # it answers at once: it has its labels back
    (restored,) = again.students.all()  # type: ignore[union-attr]
    assert restored.id == trained.id
    assert restored.labels == 6
    assert restored.agreed == trained.agreed

    other: HintService = await make_service(RecordingBackend(model_id="recording-v2"), config)
    (hint,) = await other.hints([request])
    assert hint.reason is UnavailableReason.unsure
    (fresh,) = other.students.all()  # type: ignore[union-attr]
    assert fresh.id != trained.id
    assert fresh.labels == 0


def test_every_shipped_domain_but_text_has_student_features() -> None:
    from hintrl_schemas.domains.dond import EXAMPLE_REQUEST as DOND
    from hintrl_schemas.domains.tictactoe import EXAMPLE_REQUEST as TICTACTOE

    for example in (minigrid_request(), DOND, TICTACTOE):
        request = single.validate_python(example)
        domain = server_domain(request.domain)
        features = domain.student_features(request)
        assert features is not None
        assert features.ndim == 1
        assert features.size > 0
        mask = domain.student_mask(request)
        assert mask is None or len(mask) == len(DOMAINS[request.domain].actions)


def test_students_are_one_per_options() -> None:
    students = Students(eager())
    key = {"id": "k"}
    (a,) = models([minigrid_request()])
    (b,) = models([minigrid_request(options=RELATIVE)])
    assert students.for_request(DOMAINS["minigrid"], a, key, 8) is students.for_request(
        DOMAINS["minigrid"], a, key, 8
    )
    assert (
        students.for_request(DOMAINS["minigrid"], b, key, 8).id
        != students.for_request(DOMAINS["minigrid"], a, key, 8).id
    )


# The teacher's budget counts the model's calls ----------------------------------------------


async def test_the_teacher_counts_the_states_the_model_computed_not_those_taken_out(
    make_service: Callable[..., Any],
) -> None:
    """States whose prompt is one the model answers once cost one call, not one each."""
    backend = RecordingBackend(needs_prompt=True)
    service: HintService = await make_service(backend, StudentConfig(min_confidence=0.6))
    hints = await service.hints(models(_same_prompt(4)))
    assert {h.reason for h in hints} == {UnavailableReason.unsure}
    await until(lambda: not len(service.teacher) and not service.teacher.reserved)
    await until(lambda: not service._inflight)
    assert backend.prompts == service.model_prompts == 1
    assert service.teacher.calls == 1


async def test_a_state_put_back_on_a_full_batcher_is_not_charged(
    make_service: Callable[..., Any],
) -> None:
    """While the model holds the only place in the batcher, the teacher's loop takes the
    next state out and puts it back many times: none of those passes is a call."""
    gate = asyncio.Event()
    backend = RecordingBackend(gate=gate)
    service: HintService = await make_service(
        backend, StudentConfig(min_confidence=0.6), max_queue=1, max_concurrent_batches=1
    )
    await service.hints(models(distinct_requests(3)))
    await until(lambda: backend.started.is_set())
    await asyncio.sleep(0.2)  # the loop meets the full batcher again and again
    assert service.teacher.calls == 0  # nothing computed yet
    gate.set()
    await until(lambda: service.teacher.calls == 3 and not service._inflight)
    assert backend.prompts == 3
    assert service.teacher.reserved == 0


def test_the_budget_counts_each_state_it_held_back_once() -> None:
    queue: TeacherQueue[str] = TeacherQueue(maxlen=100, rate_per_s=None, per_thousand=10.0)
    for key in "abc":
        queue.offer(key, key)
    for _ in range(5):  # the teacher's loop asks again and again
        assert queue.take(0.0, hints_answered=50) is None
    assert queue.over_budget == 3
    assert queue.take(0.0, hints_answered=100) == "c"
    queue.settle(sent=False)  # never reached the model: the share is still there
    assert queue.calls == 0
    assert queue.take(0.0, hints_answered=100) == "b"
    queue.settle(sent=True)
    assert queue.calls == 1
    assert queue.take(0.0, hints_answered=100) is None
    assert queue.over_budget == 3  # "a" was counted already


def test_a_save_waits_for_the_training_round_that_steps_the_optimiser(tmp_path: Path) -> None:
    """At shutdown the server saves while a round may still run in its thread: the save
    writes the optimiser after that round's step, never in the middle of one."""
    import threading

    import numpy as np

    student = _student(4, save_dir=tmp_path, save_every=10**9)
    student.observe([np.ones(4, dtype=np.float32)], [None], [1])
    stepping, release = threading.Event(), threading.Event()
    step = student.optimizer.step

    def held_step(*args: Any, **kwargs: Any) -> Any:
        stepping.set()
        assert release.wait(10)
        return step(*args, **kwargs)

    student.optimizer.step = held_step  # type: ignore[method-assign]
    training = threading.Thread(target=student.train_round)
    training.start()
    assert stepping.wait(10)
    saving = threading.Thread(target=student.save)
    saving.start()
    saving.join(0.5)
    assert saving.is_alive()  # held back while the round steps
    release.set()
    training.join(10)
    saving.join(10)
    import torch

    saved = torch.load(tmp_path / f"{student.id}.pt", weights_only=False)
    steps = [s["step"] for s in saved["optimizer"]["state"].values()]
    assert steps  # the round's steps are in the file, all of them
    assert all(int(s) == student.config.steps_per_label_batch for s in steps)


async def test_with_a_student_a_prompt_the_model_answered_gets_the_models_answer(
    make_service: Callable[..., Any],
) -> None:
    """The prompt level of the cache comes before the student: a state whose prompt the
    model answered for another state gets that answer, not the student's guess."""
    backend = RecordingBackend(needs_prompt=True)
    service: HintService = await make_service(backend, StudentConfig(min_confidence=0.6))
    first, later = models(_same_prompt(2)[:1]), models(_same_prompt(2)[1:])
    (unsure,) = await service.hints(first)
    assert unsure.reason is UnavailableReason.unsure
    await until(lambda: service.teacher.calls == 1 and not service._inflight)
    await until(lambda: not service._writes)
    (hint,) = await service.hints(later)
    assert hint.available
    assert hint.source is HintSource.cache
    assert backend.prompts == 1  # no second model call
    (student,) = service.students.all()  # type: ignore[union-attr]
    assert student.labels == 2  # the shared answer taught the student too
    assert not len(service.teacher)  # and the state is not queued for the model
