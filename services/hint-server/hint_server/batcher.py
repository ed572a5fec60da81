"""A micro-batcher: many concurrent submissions, few backend calls.

The first item of a batch opens a window of ``max_wait_s`` (a monotonic deadline); the batch is
sent when it is full or the window closes. Every submitted item's future is answered: with
its result, or with the exception the batch raised, or with ``BatcherClosed`` when the batcher
is stopped before the item could run.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections import deque
from collections.abc import Awaitable, Callable, Sequence
from typing import Generic, TypeVar

T = TypeVar("T")
R = TypeVar("R")

log = logging.getLogger(__name__)


class QueueFull(Exception):
    """More items than ``max_queue`` would be waiting or running."""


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
        on_depth: Callable[[int], None] | None = None,
    ) -> None:
        self._process = process
        self.max_batch_size = max_batch_size
        self.max_wait_s = max_wait_s
        self.max_queue = max_queue
        self._slots = asyncio.Semaphore(max_concurrent)
        self._items: deque[tuple[T, asyncio.Future[R]]] = deque()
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

    def free(self) -> int:
        return self.max_queue - self._depth

    def start(self) -> None:
        if self._worker is None:
            self._worker = asyncio.create_task(self._collect(), name="micro-batcher")

    def submit(self, item: T) -> asyncio.Future[R]:
        if self._closed:
            raise BatcherClosed("the batcher is stopped")
        if self._depth >= self.max_queue:
            raise QueueFull(f"{self._depth} items already queued (max_queue={self.max_queue})")
        future: asyncio.Future[R] = asyncio.get_running_loop().create_future()
        self._items.append((item, future))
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
        left = list(self._items)
        self._items.clear()
        self._answer_error(left, BatcherClosed("the server shut down before this item ran"))
        self._set_depth(self._depth - len(left))

    async def _collect(self) -> None:
        while True:
            if not self._items:
                if self._closed:
                    return
                self._wakeup.clear()
                await self._wakeup.wait()
                continue
            # The window opens at the first item; a closing batcher sends what it has at once.
            deadline = time.monotonic() + self.max_wait_s
            while len(self._items) < self.max_batch_size and not self._closed:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    break
                self._wakeup.clear()
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(self._wakeup.wait(), remaining)
            await self._slots.acquire()
            size = min(len(self._items), self.max_batch_size)
            batch = [self._items.popleft() for _ in range(size)]
            task = asyncio.create_task(self._run(batch))
            self._running.add(task)
            task.add_done_callback(self._running.discard)

    async def _run(self, batch: list[tuple[T, asyncio.Future[R]]]) -> None:
        try:
            results = await self._process([item for item, _ in batch])
            if len(results) != len(batch):
                raise RuntimeError(f"batch of {len(batch)} answered with {len(results)} results")
        except asyncio.CancelledError:
            self._answer_error(batch, BatcherClosed("the batch was cancelled at shutdown"))
            raise
        except Exception as exc:
            log.exception("batch of %d failed", len(batch))
            self._answer_error(batch, exc)
        else:
            for (_, future), result in zip(batch, results, strict=True):
                if not future.done():
                    future.set_result(result)
        finally:
            self._set_depth(self._depth - len(batch))
            self._slots.release()

    @staticmethod
    def _answer_error(batch: list[tuple[T, asyncio.Future[R]]], exc: BaseException) -> None:
        for _, future in batch:
            if not future.done():
                future.set_exception(exc)

    def _set_depth(self, depth: int) -> None:
        self._depth = depth
        if self._on_depth is not None:
            self._on_depth(depth)
