from __future__ import annotations

import asyncio

import pytest

from hint_server.batcher import BatcherClosed, MicroBatcher, QueueFull


class Doubler:
    def __init__(self, gate: asyncio.Event | None = None, fail: bool = False) -> None:
        self.calls: list[list[int]] = []
        self.called = asyncio.Event()
        self.gate = gate
        self.fail = fail

    async def __call__(self, items: list[int]) -> list[int]:
        self.calls.append(items)
        self.called.set()
        if self.gate is not None:
            await self.gate.wait()
        if self.fail:
            raise ValueError("boom")
        return [2 * i for i in items]


def batcher(process: Doubler, **kwargs: float) -> MicroBatcher[int, int]:
    options = {"max_batch_size": 64, "max_wait_s": 0.05, "max_queue": 1000, **kwargs}
    b: MicroBatcher[int, int] = MicroBatcher(process, **options)  # type: ignore[arg-type]
    b.start()
    return b


async def test_concurrent_submissions_share_one_call() -> None:
    process = Doubler()
    b = batcher(process)
    results = await asyncio.gather(*(b.submit(i) for i in range(10)))
    assert results == [2 * i for i in range(10)]
    assert process.calls == [list(range(10))]
    assert b.depth == 0
    await b.stop(1)


async def test_a_full_batch_goes_at_once_and_the_rest_follows() -> None:
    process = Doubler()
    b = batcher(process, max_batch_size=4, max_wait_s=60)
    futures = [b.submit(i) for i in range(8)]
    assert await asyncio.gather(*futures) == [2 * i for i in range(8)]
    assert process.calls == [[0, 1, 2, 3], [4, 5, 6, 7]]
    await b.stop(1)


async def test_a_failing_batch_answers_every_waiter() -> None:
    b = batcher(Doubler(fail=True))
    futures = [b.submit(i) for i in range(5)]
    results = await asyncio.gather(*futures, return_exceptions=True)
    assert all(isinstance(r, ValueError) for r in results)
    assert b.depth == 0
    await b.stop(1)


async def test_concurrency_is_bounded_and_work_queues_behind() -> None:
    gate = asyncio.Event()
    process = Doubler(gate)
    b = batcher(process, max_batch_size=2, max_wait_s=0, max_concurrent=1)
    futures = [b.submit(i) for i in range(6)]
    await process.called.wait()
    for _ in range(20):  # give the collector every chance to start another batch
        await asyncio.sleep(0)
    assert process.calls == [[0, 1]]  # the other batches wait for the slot
    gate.set()
    assert await asyncio.gather(*futures) == [0, 2, 4, 6, 8, 10]
    assert [len(c) for c in process.calls] == [2, 2, 2]
    await b.stop(1)


async def test_the_queue_is_bounded() -> None:
    gate = asyncio.Event()
    b = batcher(Doubler(gate), max_queue=3)
    futures = [b.submit(i) for i in range(3)]
    assert b.free() == 0
    with pytest.raises(QueueFull):
        b.submit(99)
    gate.set()
    await asyncio.gather(*futures)
    assert b.free() == 3
    await b.stop(1)


async def test_stop_runs_what_was_accepted_then_refuses() -> None:
    process = Doubler()
    b = batcher(process, max_wait_s=60)
    futures = [b.submit(i) for i in range(3)]
    await b.stop(5)
    assert [f.result() for f in futures] == [0, 2, 4]
    with pytest.raises(BatcherClosed):
        b.submit(1)


async def test_stop_fails_what_cannot_finish_in_time() -> None:
    b = batcher(Doubler(asyncio.Event()), max_wait_s=0)
    futures = [b.submit(i) for i in range(3)]
    await b.stop(0.01)
    assert all(isinstance(f.exception(), BatcherClosed) for f in futures)


async def test_lanes_take_turns_so_a_backlog_does_not_delay_a_newcomer() -> None:
    gate = asyncio.Event()
    process = Doubler(gate)
    b = batcher(process, max_batch_size=4, max_wait_s=0)
    flood = [b.submit(i, lane="flood") for i in range(100)]
    await process.called.wait()  # the first batch (flood only) holds the one slot
    few = [b.submit(1000 + i, lane="few") for i in range(3)]
    gate.set()
    await asyncio.gather(*flood, *few)
    # The second batch already alternates: the newcomer waited one batch, not 24.
    assert process.calls[1] == [4, 1000, 5, 1001]
    assert process.calls[2] == [6, 1002, 7, 8]
    assert sorted(i for call in process.calls for i in call) == [*range(100), 1000, 1001, 1002]
    await b.stop(1)


async def test_one_lane_cannot_take_more_than_its_share() -> None:
    gate = asyncio.Event()
    b = batcher(Doubler(gate), max_queue=10, max_per_lane=4)
    mine = [b.submit(i, lane="a") for i in range(4)]
    assert b.free("a") == 0
    with pytest.raises(QueueFull, match="'a'"):
        b.submit(99, lane="a")
    theirs = [b.submit(i, lane="b") for i in range(4)]
    assert b.lane_depth("b") == 4
    assert b.depth == 8
    gate.set()
    await asyncio.gather(*mine, *theirs)
    assert b.free("a") == 4
    assert b.lane_depth("a") == 0
    await b.stop(1)
