"""A micro-batcher: many concurrent submissions, few backend calls, fair between clients.

The first item of a batch opens a window of ``max_wait_s`` (a monotonic deadline); the batch is
sent when it is full or the window closes. Every submitted item's future is answered: with
its result, or with the exception the batch raised, or with ``BatcherClosed`` when the batcher
is stopped before the item could run.

Items wait in one lane per client and batches take from the lanes in turn, so a client that
queues thousands of items delays another client's few by at most one item per batch, not by
the whole backlog. ``max_per_lane`` bounds what one client may hold, so a flood cannot fill
the queue either.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections import Counter, OrderedDict, deque
from collections.abc import Awaitable, Callable, Sequence
from dataclasses import dataclass
from typing import Generic, TypeVar

T = TypeVar("T")
R = TypeVar("R")

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class _Entry(Generic[T, R]):
    item: T
    future: asyncio.Future[R]
    lane: str


class QueueFull(Exception):
    """More items than ``max_queue`` (or ``max_per_lane`` for one lane) would be queued."""


class BatcherClosed(Exception):
    """The batcher was stopped; nothing more is accepted."""


class MicroBatcher(Generic[T, R]):
    def __init__(
        self,
        process: Callable[[list[T]], Awaitable[Sequence[R]]],
        *,
        max_batch_size: int,
        max_wait_s: float,
        max_queue: int,
        max_concurrent: int = 1,
        max_per_lane: int | None = None,
        on_depth: Callable[[int], None] | None = None,
    ) -> None:
        self._process = process
        self.max_batch_size = max_batch_size
        self.max_wait_s = max_wait_s
        self.max_queue = max_queue
        self.max_per_lane = max_per_lane or max_queue
        self._slots = asyncio.Semaphore(max_concurrent)
        # Lanes with waiting items, in the order they are served next (an OrderedDict rotates).
        self._lanes: OrderedDict[str, deque[_Entry[T, R]]] = OrderedDict()
        self._waiting = 0
        self._lane_depth: Counter[str] = Counter()
        self._wakeup = asyncio.Event()
        self._running: set[asyncio.Task[None]] = set()
        self._worker: asyncio.Task[None] | None = None
        self._closed = False
        self._depth = 0
        self._on_depth = on_depth

    @property
    def depth(self) -> int:
        """Items accepted and not yet answered."""
        return self._depth

    def lane_depth(self, lane: str) -> int:
        """Items of ``lane`` accepted and not yet answered."""
        return self._lane_depth[lane]

    def free(self, lane: str = "") -> int:
        """How many more items ``lane`` may submit now."""
        return min(self.max_queue - self._depth, self.max_per_lane - self._lane_depth[lane])

    def start(self) -> None:
        if self._worker is None:
            self._worker = asyncio.create_task(self._collect(), name="micro-batcher")

    def submit(self, item: T, lane: str = "") -> asyncio.Future[R]:
        if self._closed:
            raise BatcherClosed("the batcher is stopped")
        if self._depth >= self.max_queue:
            raise QueueFull(f"{self._depth} items already queued (max_queue={self.max_queue})")
        if self._lane_depth[lane] >= self.max_per_lane:
            raise QueueFull(
                f"{self._lane_depth[lane]} items of {lane!r} already queued "
                f"(max_per_lane={self.max_per_lane})"
            )
        future: asyncio.Future[R] = asyncio.get_running_loop().create_future()
        self._lanes.setdefault(lane, deque()).append(_Entry(item, future, lane))
        self._waiting += 1
        self._lane_depth[lane] += 1
        self._set_depth(self._depth + 1)
        self._wakeup.set()
        return future

    async def stop(self, timeout_s: float) -> None:
        """Stop accepting; run what was accepted for up to ``timeout_s``, then fail the rest."""
        self._closed = True
        self._wakeup.set()
        deadline = time.monotonic() + timeout_s
        if self._worker is not None:
            # The worker sends what is queued; only then are all its batches known.
            await asyncio.wait([self._worker], timeout=timeout_s)
            self._worker.cancel()
        if self._running:
            remaining = max(0.0, deadline - time.monotonic())
            _, late = await asyncio.wait(list(self._running), timeout=remaining)
            for task in late:
                task.cancel()
            await asyncio.gather(*late, return_exceptions=True)
        left = [entry for lane in self._lanes.values() for entry in lane]
        self._lanes.clear()
        self._waiting = 0
        self._answer_error(left, BatcherClosed("the server shut down before this item ran"))
        self._release(left)

    async def _collect(self) -> None:
        while True:
            if not self._waiting:
                if self._closed:
                    return
                self._wakeup.clear()
                await self._wakeup.wait()
                continue
            # The window opens at the first item; a closing batcher sends what it has at once.
            deadline = time.monotonic() + self.max_wait_s
            while self._waiting < self.max_batch_size and not self._closed:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    break
                self._wakeup.clear()
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(self._wakeup.wait(), remaining)
            await self._slots.acquire()
            task = asyncio.create_task(self._run(self._take_batch()))
            self._running.add(task)
            task.add_done_callback(self._running.discard)

    def _take_batch(self) -> list[_Entry[T, R]]:
        """Up to ``max_batch_size`` items, one lane at a time in turn (round robin)."""
        batch: list[_Entry[T, R]] = []
        while self._lanes and len(batch) < self.max_batch_size:
            lane, entries = next(iter(self._lanes.items()))
            batch.append(entries.popleft())
            if entries:
                self._lanes.move_to_end(lane)
            else:
                del self._lanes[lane]
        self._waiting -= len(batch)
        return batch

    async def _run(self, batch: list[_Entry[T, R]]) -> None:
        try:
            results = await self._process([entry.item for entry in batch])
            if len(results) != len(batch):
                raise RuntimeError(f"batch of {len(batch)} answered with {len(results)} results")
        except asyncio.CancelledError:
            self._answer_error(batch, BatcherClosed("the batch was cancelled at shutdown"))
            raise
        except Exception as exc:
            log.exception("batch of %d failed", len(batch))
            self._answer_error(batch, exc)
        else:
            for entry, result in zip(batch, results, strict=True):
                if not entry.future.done():
                    entry.future.set_result(result)
        finally:
            self._release(batch)
            self._slots.release()

    @staticmethod
    def _answer_error(batch: list[_Entry[T, R]], exc: BaseException) -> None:
        for entry in batch:
            if not entry.future.done():
                entry.future.set_exception(exc)

    def _release(self, batch: list[_Entry[T, R]]) -> None:
        for entry in batch:
            self._lane_depth[entry.lane] -= 1
            if not self._lane_depth[entry.lane]:
                del self._lane_depth[entry.lane]
        self._set_depth(self._depth - len(batch))

    def _set_depth(self, depth: int) -> None:
        self._depth = depth
        if self._on_depth is not None:
            self._on_depth(depth)
