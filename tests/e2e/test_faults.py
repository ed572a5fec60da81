"""Training survives everything around it failing: the faults of RELIABILITY.md, end to end.

Each test runs real processes on loopback (a ``hint-server``, real Minigrid envs, PPO) and
stays under a minute. SIGTERM during a burst is in ``test_server_process.py``.
"""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar

import httpx
import numpy as np
import pytest

from hintrl_schemas import Hint
from rl_trainer.core.client import HintClient
from rl_trainer.running import parts as parts_module
from rl_trainer.running.run import RunResult, run_one
from rl_trainer.train import TrainArgs
from tests.helpers import distinct_requests
from tests.processes import RedisProcess, ServerProcess, wait_until

pytestmark = pytest.mark.slow


class RecordingClient(HintClient):
    """The trainer's client, noting when each call began and returned, and how many hints it
    carried: ``calls`` holds (returned, available, n), ``began`` each call's start."""

    made: ClassVar[list[RecordingClient]] = []

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.calls: list[tuple[float, int, int]] = []
        self.began: list[float] = []
        self.returned: list[Hint] = []
        RecordingClient.made.append(self)

    def hints(self, requests: Sequence[dict[str, Any]]) -> list[Hint]:
        began = time.monotonic()
        return self._record(began, super().hints(requests))

    def skip(self, n: int) -> list[Hint]:
        began = time.monotonic()
        return self._record(began, super().skip(n))

    def _record(self, began: float, hints: list[Hint]) -> list[Hint]:
        self.began.append(began)
        self.calls.append((time.monotonic(), sum(h.available for h in hints), len(hints)))
        self.returned.extend(hints)
        return hints


@pytest.fixture
def recording(monkeypatch: pytest.MonkeyPatch) -> type[RecordingClient]:
    RecordingClient.made = []
    monkeypatch.setattr(parts_module, "HintClient", RecordingClient)
    return RecordingClient


def metric(server: ServerProcess, name: str) -> float:
    text = httpx.get(f"{server.url}/metrics", timeout=5).text
    return sum(float(line.rsplit(" ", 1)[1]) for line in text.splitlines() if line.startswith(name))


class TrainingThread(threading.Thread):
    def __init__(self, args: TrainArgs, server_url: str) -> None:
        super().__init__(daemon=True)
        self.args, self.server_url = args, server_url
        self.result: RunResult | None = None
        self.error: BaseException | None = None
        self.wall_s = 0.0

    def run(self) -> None:
        started = time.monotonic()
        try:
            self.result = run_one(self.args, 0, self.server_url)
        except BaseException as exc:
            self.error = exc
        self.wall_s = time.monotonic() - started


def short_run(tmp_path: Path, **changes: Any) -> TrainArgs:
    base = TrainArgs(
        hints="llm",
        frames=8192,
        n_envs=4,
        deadline_ms=500,
        out=tmp_path,
        progress=False,
        near_cache=0,  # every hint crosses the wire: these tests are about the wire's faults
    )
    return TrainArgs(**{**base.__dict__, "plot": False, **changes})


def test_the_server_killed_mid_training_and_restarted(
    tmp_path: Path, recording: type[RecordingClient]
) -> None:
    server = ServerProcess()
    training = TrainingThread(short_run(tmp_path), server.url)
    training.start()
    try:
        wait_until(lambda: bool(recording.made) and len(recording.made[0].calls) >= 20, 60, "hints")
        client = recording.made[0]
        server.kill()
        killed = time.monotonic()
        # The calls the assertions count: begun after the kill, and returned.
        wait_until(lambda: sum(b > killed for b in client.began) >= 20, 30, "steps in the outage")
        restarting = time.monotonic()
        server.start()  # the same port; returns once /readyz is 200
        ready = time.monotonic()
        training.join(timeout=120)
    finally:
        server.stop()
    assert training.error is None
    assert training.result is not None
    assert training.result.summary["frames"] == 8192
    # A call in the outage began after the kill (an answer already in the socket may still
    # arrive after it) and returned before the restart began (the new server answers before
    # its /readyz is seen).
    outage = [
        c
        for b, c in zip(client.began, client.calls, strict=True)
        if killed < b and c[0] < restarting
    ]
    assert len(outage) >= 20
    assert all(available == 0 for _, available, _ in outage)  # neutral hints only
    # Hints come back once the server is: a behaviour, not a time (how soon depends on the
    # machine's load; CI saw 2.2 s idle where a loaded run saw less, so no bound is asserted).
    back = [t for t, available, _ in client.calls if t > ready and available]
    assert back, "no hint was shown after the server came back"
    print(f"outage: {len(outage)} calls neutral; hints back {back[0] - ready:.2f} s after ready")
    assert training.result.summary["client"]["fallbacks"]["unreachable"] > 0


class SteadyTrainer(threading.Thread):
    """A trainer's client asking for 8 states per step, back to back, until stopped."""

    def __init__(self, url: str) -> None:
        super().__init__(daemon=True)
        self.client = HintClient(url, timeout_s=2, breaker_failures=1_000)
        self.stopping = threading.Event()
        self.statuses: list[int] = []

    def run(self) -> None:
        states = distinct_requests(200)
        step = 0
        with self.client:
            while not self.stopping.is_set():
                self.client.hints([states[(step * 8 + i) % 200] for i in range(8)])
                step += 1


def test_redis_stopped_and_restarted_mid_run(redis_process: RedisProcess) -> None:
    server = ServerProcess("--cache-url", redis_process.url, "--cache-retry-s", "0.2")
    trainer = SteadyTrainer(server.url)

    def cache_state() -> str:
        readiness: str = httpx.get(f"{server.url}/readyz", timeout=2).json()["cache"]
        return readiness

    try:
        trainer.start()
        wait_until(lambda: trainer.client.stats.calls >= 20, 30, "the trainer's first calls")
        redis_process.stop()
        wait_until(lambda: cache_state() == "degraded", 10, "/readyz saying degraded")
        calls_during = trainer.client.stats.calls
        wait_until(lambda: trainer.client.stats.calls >= calls_during + 20, 30, "calls")
        redis_process.start()
        wait_until(lambda: cache_state() == "ok", 10, "/readyz recovering")
        calls_after = trainer.client.stats.calls
        hits_before = trainer.client.stats.sources["cache"]
        # 200 states, 8 a step: the emptied Redis is refilled in 25 steps, then hit.
        wait_until(lambda: trainer.client.stats.calls >= calls_after + 60, 30, "calls")
        trainer.stopping.set()
        trainer.join(timeout=10)
        metrics = httpx.get(f"{server.url}/metrics", timeout=5).text
    finally:
        trainer.stopping.set()
        server.stop()
    stats = trainer.client.stats
    print(
        f"redis outage: {stats.calls} calls, {stats.hints} hints, failures {dict(stats.failures)}"
    )
    assert stats.failures == {}  # no 5xx, nothing refused: every call answered
    assert stats.fallbacks == {}  # and every hint available, Redis or not
    assert 'hintrl_http_requests_total{route="/v1/hints",status="200"}' in metrics
    assert 'status="500"' not in metrics
    assert stats.sources["cache"] > hits_before  # the restarted Redis serves again


def test_a_backend_ten_times_slower_than_the_deadline(
    tmp_path: Path, recording: type[RecordingClient]
) -> None:
    server = ServerProcess("--mock-latency-ms", "1000")
    training = TrainingThread(short_run(tmp_path, deadline_ms=100), server.url)
    try:
        training.run()
        timeouts = metric(server, 'hintrl_fallbacks_total{reason="timeout"}')
    finally:
        server.stop()
    assert training.error is None
    assert training.result is not None
    client = recording.made[0]
    assert client.stats.fallbacks["timeout"] == timeouts > 0  # every late hint is counted
    assert client.stats.late_calls >= 3
    # The trainer stops waiting on a server that never answers in time: the calls that did
    # wait (for the deadline) take a small share of the run.
    waited_s = sum(client.stats.latency_ms) / 1000
    print(f"slow backend: waited {waited_s:.2f} s of {training.wall_s:.1f} s; {timeouts:.0f} late")
    assert waited_s < 0.1 * training.wall_s, (waited_s, training.wall_s)


def test_half_the_answers_malformed(tmp_path: Path, recording: type[RecordingClient]) -> None:
    from stable_baselines3.common.vec_env import DummyVecEnv

    from rl_trainer.core.hint_sources import ServerHints
    from rl_trainer.core.wrappers import HintObservation
    from rl_trainer.domains.minigrid import make_env

    server = ServerProcess("--mock-malformed-rate", "0.5", "--mock-seed", "3")
    client = RecordingClient(server.url, timeout_s=2)
    venv = HintObservation(
        DummyVecEnv([lambda: make_env("BabyAI-GoToObj-v0")] * 4),
        ServerHints(client, options={}, deadline_ms=1000),
    )
    try:
        venv.seed(0)
        obs: Any = venv.reset()
        rng = np.random.default_rng(0)
        seen = []
        for _ in range(150):
            seen.append((obs["hint"].copy(), obs["hint_available"].copy()))
            obs, *_ = venv.step(rng.integers(0, 3, size=4))
        invalid_counted = metric(server, "hintrl_invalid_outputs_total")
        invalid_answered = metric(server, 'hintrl_fallbacks_total{reason="invalid_output"}')
    finally:
        venv.close()
        server.stop()
    n_actions = venv.core.n_actions  # the hint wrapper's core holds the count
    for hint, available in seen:
        for row, flag in zip(hint, available[:, 0], strict=True):
            # One valid action, or the neutral hint: nothing else reaches the agent.
            assert row.shape == (n_actions,)
            assert row.sum() == flag
            assert set(np.unique(row)) <= {0.0, 1.0}
    model_answers = [h for h in client.returned if h.source.value in ("mock", "fallback")]
    invalid = [h for h in client.returned if h.reason is not None]
    assert all(h.reason.value == "invalid_output" for h in invalid if h.reason is not None)
    assert client.stats.fallbacks["invalid_output"] == invalid_answered == len(invalid)
    print(f"malformed: {invalid_counted:.0f} of {len(model_answers)} answers invalid, all counted")
    assert 0.3 < invalid_counted / len(model_answers) < 0.7
    assert all(
        h.action is not None and 0 <= h.action < n_actions for h in client.returned if h.available
    )


class HealthProbe(threading.Thread):
    """Times ``GET /healthz`` every 10 ms from a thread and connection of its own."""

    def __init__(self, url: str) -> None:
        super().__init__(daemon=True)
        self.url = url
        self.latencies: list[float] = []
        self.stopping = threading.Event()

    def run(self) -> None:
        with httpx.Client(base_url=self.url, timeout=5) as client:
            while not self.stopping.wait(0.01):
                started = time.perf_counter()
                assert client.get("/healthz").status_code == 200
                self.latencies.append(time.perf_counter() - started)


def test_a_flood_beyond_max_queue_is_shed_and_healthz_stays_fast() -> None:
    server = ServerProcess(
        "--mock-latency-ms", "200", "--max-queue", "64", "--max-batch-size", "16"
    )

    async def flood(round_: int) -> list[httpx.Response]:
        limits = httpx.Limits(max_connections=300)
        async with httpx.AsyncClient(base_url=server.url, timeout=30, limits=limits) as client:
            requests = distinct_requests(252, goal=f"go to the red ball {round_}")
            return await asyncio.gather(
                *(client.post("/v1/hint", json={**r, "deadline_ms": 5000}) for r in requests)
            )

    probe = HealthProbe(server.url)
    try:
        before = server.rss_mb()
        probe.start()
        rounds = [asyncio.run(flood(i)) for i in range(4)]
        probe.stopping.set()
        probe.join(timeout=10)
        after = server.rss_mb()
    finally:
        server.stop()
    for responses in rounds:
        assert {r.status_code for r in responses} == {200, 503}
        shed = [r for r in responses if r.status_code == 503]
        assert all(int(r.headers["retry-after"]) >= 1 for r in shed)
        assert all(r.json()["error"]["type"] == "overloaded" for r in shed)
        assert sum(r.status_code == 200 for r in responses) >= 64
    shed_total = sum(r.status_code == 503 for responses in rounds for r in responses)
    print(
        f"flood: {shed_total} of {252 * len(rounds)} shed; /healthz median "
        f"{1000 * float(np.median(probe.latencies)):.1f} ms, max {1000 * max(probe.latencies):.0f}"
        f" ms; RSS {before:.0f} -> {after:.0f} MB"
    )
    assert len(probe.latencies) > 20
    # Typically milliseconds; the worst is the event loop parsing 252 requests arriving at
    # once on 2 cores shared with the flooding client (0.3 s here).
    assert float(np.median(probe.latencies)) < 0.05
    assert max(probe.latencies) < 1.0, sorted(probe.latencies)[-5:]
    assert after - before < 40, (before, after)
