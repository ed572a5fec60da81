"""Load: several simulated trainers, each with many envs, against one hint server.

Each trainer is a process with the trainer's own ``HintClient`` (its own ``X-Client-Id``)
that sends one batch of ``--envs`` states per step, as a vectorized env would, back to back
for ``--seconds``. States come from a pool shared by all trainers, so that hits, misses and
single-flight mix as they do when trainers explore the same env. The server runs as its own
process: mock backend (``--mock-latency-ms`` per batch call), Redis cache. Prints the figures
and writes them into BENCHMARKS.md.

    python benchmarks/load.py [--trainers 8 --envs 16 --seconds 20 --redis redis://...]
"""

from __future__ import annotations

import argparse
import multiprocessing
import random
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks.report import machine, update_section  # noqa: E402
from hintrl_schemas.domains.minigrid import EXAMPLE_REQUEST  # noqa: E402
from rl_trainer.core.client import HintClient  # noqa: E402
from rl_trainer.core.local_server import local_hint_server_process  # noqa: E402

COLORS = range(6)
OBJECTS = (5, 6, 7)  # key, ball, box


def state_pool(size: int, seed: int = 0) -> list[dict[str, Any]]:
    """``size`` distinct, valid Minigrid requests: one object somewhere in an empty room."""
    rng = random.Random(seed)
    seen: set[tuple[int, ...]] = set()
    pool: list[dict[str, Any]] = []
    while len(pool) < size:
        x, y, obj, color, direction = (
            rng.randrange(7),
            rng.randrange(6),
            rng.choice(OBJECTS),
            rng.choice(COLORS),
            rng.randrange(4),
        )
        extra = rng.randrange(1_000)  # a second, wall cell: many more distinct rooms
        key = (x, y, obj, color, direction, extra)
        if key in seen:
            continue
        seen.add(key)
        image = [[[1, 0, 0] for _ in range(7)] for _ in range(7)]
        image[extra % 7][(extra // 7) % 7] = [2, 5, 0]
        image[x][y] = [obj, color, 0]
        request = {**EXAMPLE_REQUEST, "state": {"image": image, "direction": direction}}
        request.pop("deadline_ms", None)
        pool.append(request)
    return pool


@dataclass(frozen=True)
class TrainerResult:
    calls: int
    hints: int
    errors: int
    latencies_ms: list[float]
    sources: dict[str, int]


def simulated_trainer(
    url: str, name: str, envs: int, seconds: float, pool_size: int, seed: int
) -> TrainerResult:
    pool = state_pool(pool_size)
    rng = random.Random(seed)
    client = HintClient(url, timeout_s=2.0, client_id=name, breaker_failures=1_000_000)
    deadline = time.monotonic() + seconds
    with client:
        while time.monotonic() < deadline:
            client.hints([{**rng.choice(pool), "deadline_ms": 1000} for _ in range(envs)])
    stats = client.stats
    return TrainerResult(
        calls=stats.calls,
        hints=stats.hints,
        errors=sum(stats.failures.values()),
        latencies_ms=list(stats.latency_ms),
        sources=dict(stats.sources),
    )


@dataclass(frozen=True)
class LoadResult:
    trainers: int
    envs: int
    seconds: float
    """Each trainer's time of asking."""
    wall_s: float
    """The whole run, with the trainers' start-up (spawned processes import the client)."""
    calls: int
    hints: int
    errors: int
    fallbacks: int
    p50_ms: float
    p99_ms: float
    hints_per_s: float
    cache_hit_rate: float
    server_peak_rss_mb: float


def run_load(
    url: str,
    server_pid: int,
    *,
    trainers: int,
    envs: int,
    seconds: float,
    pool_size: int = 20_000,
) -> LoadResult:
    context = multiprocessing.get_context("spawn")
    started = time.monotonic()
    with context.Pool(trainers) as pool:
        jobs = [
            pool.apply_async(simulated_trainer, (url, f"trainer-{i}", envs, seconds, pool_size, i))
            for i in range(trainers)
        ]
        results = [job.get(timeout=seconds + 120) for job in jobs]
    elapsed = time.monotonic() - started
    latencies = [ms for r in results for ms in r.latencies_ms] or [0.0]
    sources: dict[str, int] = {}
    for r in results:
        for source, n in r.sources.items():
            sources[source] = sources.get(source, 0) + n
    answered = sum(sources.values()) or 1
    return LoadResult(
        trainers=trainers,
        envs=envs,
        seconds=seconds,
        wall_s=round(elapsed, 1),
        calls=sum(r.calls for r in results),
        hints=sum(r.hints for r in results),
        errors=sum(r.errors for r in results),
        fallbacks=sources.get("fallback", 0),
        p50_ms=round(float(np.percentile(latencies, 50)), 2),
        p99_ms=round(float(np.percentile(latencies, 99)), 2),
        hints_per_s=round(sum(r.hints for r in results) / seconds, 1),
        cache_hit_rate=round(sources.get("cache", 0) / answered, 3),
        server_peak_rss_mb=peak_rss_mb(server_pid),
    )


def peak_rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):  # the kernel's high-water mark of resident memory
            return round(int(line.split()[1]) / 1024, 1)
    return float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trainers", type=int, default=8)
    parser.add_argument("--envs", type=int, default=16)
    parser.add_argument("--seconds", type=float, default=20)
    parser.add_argument("--mock-latency-ms", type=float, default=5)
    parser.add_argument("--redis", default="redis://127.0.0.1:6379/15")
    options = parser.parse_args()

    import redis

    redis.Redis.from_url(options.redis).flushdb()  # a database of its own, emptied: a cold start
    server_args = ["--backend", "mock", "--cache-url", options.redis]
    server_args += ["--mock-latency-ms", str(options.mock_latency_ms)]
    with local_hint_server_process(server_args, ready_timeout_s=60) as server:
        result = run_load(
            server.url,
            server.pid,
            trainers=options.trainers,
            envs=options.envs,
            seconds=options.seconds,
        )
    command = " ".join(["python benchmarks/load.py", *sys.argv[1:]])
    rows = "\n".join(f"| {k} | {v} |" for k, v in result.__dict__.items())
    body = (
        f"{machine()}\n\nCommand: `{command}`. Server: `hint-server {' '.join(server_args)}` "
        "(one process; the trainers, Redis and the server share the machine's cores). "
        "Latency is per call (one batch of envs states), in the trainer.\n\n"
        f"| figure | value |\n|---|---|\n{rows}\n"
    )
    print(body)
    update_section(ROOT / "BENCHMARKS.md", "load", "Load: many trainers, one server", body)


if __name__ == "__main__":
    main()
