"""Eight simulated trainers with 16 envs each against one server: no errors, no fallbacks.

The figures (latency, hints/s, peak memory) are ``benchmarks/load.py``'s, in BENCHMARKS.md;
this run is short and asserts only what must hold at any speed.
"""

from __future__ import annotations

import pytest

from benchmarks.load import run_load
from rl_trainer.core.local_server import local_hint_server_process
from tests.processes import RedisProcess

pytestmark = pytest.mark.slow


def test_eight_trainers_of_sixteen_envs_get_every_hint(redis_process: RedisProcess) -> None:
    # A Redis of its own starts empty: the hit rate is this run's.
    args = ["--backend", "mock", "--cache-url", redis_process.url]
    with local_hint_server_process(args, ready_timeout_s=60) as server:
        result = run_load(server.url, server.pid, trainers=8, envs=16, seconds=4, pool_size=5_000)
    assert result.errors == 0
    assert result.fallbacks == 0  # every hint answered in time (mock: 1 s deadline)
    assert result.calls >= 8
    assert result.hints == 16 * result.calls
    assert 0 < result.cache_hit_rate < 1
