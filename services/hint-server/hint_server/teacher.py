"""The model's calls that teach the student: which states wait, in what order, and how many
may go (issue 28).

States the student answered, or was unsure of, wait here for the model: at most ``maxlen``,
each once (a state offered again moves to the front), the newest first as in ONI, since the
newest states are where the agent is now; when full, the oldest are dropped. The budget
caps the model's share of the work, for a hosted model's bill: at most ``rate_per_s``
calls a second (a token bucket one second deep) and at most ``per_thousand`` calls per
1,000 hints the server answered. A call is a state the model computed: a state taken out
is reserved against the budget, and ``settle`` says whether the model computed it; one
skipped (in flight already), put back (the batcher full) or answered by another state's
call of the same prompt costs nothing.

>>> queue = TeacherQueue(maxlen=2, rate_per_s=None, per_thousand=None)
>>> for key in ("a", "b", "a", "c"):
...     queue.offer(key, key.upper())
>>> queue.take(now=0.0, hints_answered=0), queue.take(now=0.0, hints_answered=0), queue.dropped
('C', 'A', 1)
>>> queue.settle(sent=True), queue.settle(sent=False), queue.calls
(None, None, 1)
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Generic, TypeVar

T = TypeVar("T")


class TeacherQueue(Generic[T]):
    def __init__(self, maxlen: int, rate_per_s: float | None, per_thousand: float | None) -> None:
        self.maxlen = maxlen
        self.rate_per_s = rate_per_s
        self.per_thousand = per_thousand
        self._waiting: OrderedDict[str, T] = OrderedDict()
        self._tokens = 1.0 if rate_per_s is None else max(1.0, rate_per_s)
        self._refilled: float | None = None
        self.calls = 0
        """States the model computed for the teacher."""
        self.reserved = 0
        """States taken out and not yet settled: in the batcher or the backend."""
        self.dropped = 0
        self._held: set[str] = set()
        self.over_budget = 0
        """States the budget held back while they waited (each counted once)."""

    def __len__(self) -> int:
        return len(self._waiting)

    def __contains__(self, key: str) -> bool:
        return key in self._waiting

    def offer(self, key: str, item: T) -> None:
        self._waiting[key] = item
        self._waiting.move_to_end(key)
        while len(self._waiting) > self.maxlen:
            dropped, _ = self._waiting.popitem(last=False)
            self._held.discard(dropped)
            self.dropped += 1

    def discard(self, key: str) -> None:
        self._waiting.pop(key, None)
        self._held.discard(key)

    def _refill(self, now: float) -> None:
        if self.rate_per_s is None:
            return
        if self._refilled is not None:
            depth = max(1.0, self.rate_per_s)
            self._tokens = min(depth, self._tokens + (now - self._refilled) * self.rate_per_s)
        self._refilled = now

    def allowed(self, now: float, hints_answered: int) -> bool:
        """Whether the budget lets one more call go now (the reserved ones counted)."""
        self._refill(now)
        if self.rate_per_s is not None and self._tokens < 1.0:
            return False
        # A call is earned whole: the n-th needs n · 1,000 / per_thousand hints answered.
        earned = self.per_thousand * hints_answered / 1000 if self.per_thousand else 0.0
        return self.per_thousand is None or self.calls + self.reserved + 1 <= earned

    def wait_s(self) -> float:
        """How long until the rate allows a call (0 when it is not what holds them back)."""
        if self.rate_per_s is None or self._tokens >= 1.0:
            return 0.0
        return (1.0 - self._tokens) / self.rate_per_s

    def take(self, now: float, hints_answered: int) -> T | None:
        """The newest waiting state, reserved against the budget, when the budget allows a
        call; else None. Each taken state is ``settle``d once."""
        if not self._waiting:
            return None
        if not self.allowed(now, hints_answered):
            held = self._waiting.keys() - self._held
            self.over_budget += len(held)
            self._held |= held
            return None
        key, item = self._waiting.popitem(last=True)
        self._held.discard(key)
        if self.rate_per_s is not None:
            self._tokens -= 1.0
        self.reserved += 1
        return item

    def settle(self, sent: bool) -> None:
        """A taken state's end: the model computed it (``sent``: a call), or it never reached
        the model, and its reservation (its rate token too) is given back."""
        self.reserved = max(0, self.reserved - 1)
        if sent:
            self.calls += 1
        elif self.rate_per_s is not None:
            self._tokens = min(max(1.0, self.rate_per_s), self._tokens + 1.0)

    def status(self) -> dict[str, int]:
        """The teacher's part of ``GET /v1/student``."""
        return {
            "calls": self.calls,
            "queued": len(self),
            "dropped": self.dropped,
            "skipped_budget": self.over_budget,
        }
