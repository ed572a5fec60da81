"""Hint caches: an in-process LRU (the default) and Redis.

Both store opaque bytes under string keys with a per-entry TTL. A cache never raises into the
request path: the Redis cache answers misses while Redis is unreachable, counts the failure,
and probes again after ``retry_s``, so the server keeps answering and reconnects by itself.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping, Sequence
from typing import Protocol, cast

from cachetools import LRUCache
from redis.asyncio import Redis
from redis.asyncio.retry import Retry
from redis.backoff import NoBackoff
from redis.exceptions import RedisError

from hint_server.metrics import Metrics

log = logging.getLogger(__name__)


class HintCache(Protocol):
    async def get_many(self, keys: Sequence[str]) -> list[bytes | None]: ...

    async def set_many(self, entries: Mapping[str, tuple[bytes, float]]) -> None:
        """Store each key's (value, ttl in seconds)."""

    async def health(self) -> str:
        """``ok`` or ``degraded``."""

    async def close(self) -> None: ...


class MemoryCache:
    """A bounded LRU whose entries expire at their own TTL (checked when read)."""

    def __init__(self, max_entries: int) -> None:
        # (value, expiry on the monotonic clock); cheaper to read than cachetools' TLRUCache.
        self._entries: LRUCache[str, tuple[bytes, float]] = LRUCache(maxsize=max_entries)

    async def get_many(self, keys: Sequence[str]) -> list[bytes | None]:
        entries = self._entries
        now = time.monotonic()
        out: list[bytes | None] = []
        for key in keys:
            entry = entries.get(key)
            if entry is None:
                out.append(None)
            elif entry[1] <= now:
                del entries[key]
                out.append(None)
            else:
                out.append(entry[0])
        return out

    async def set_many(self, entries: Mapping[str, tuple[bytes, float]]) -> None:
        now = time.monotonic()
        for key, (value, ttl_s) in entries.items():
            self._entries[key] = (value, now + ttl_s)

    async def health(self) -> str:
        return "ok"

    async def close(self) -> None:
        self._entries.clear()


class RedisCache:
    """Redis behind a bypass: a failure skips Redis for ``retry_s``, then one call probes it."""

    def __init__(self, url: str, *, timeout_s: float, retry_s: float, metrics: Metrics) -> None:
        # No client-side retries: a retry loop would hold requests while Redis is away.
        self._redis = Redis.from_url(
            url,
            socket_timeout=timeout_s,
            socket_connect_timeout=timeout_s,
            retry=Retry(NoBackoff(), 0),
        )
        self._retry_s = retry_s
        self._metrics = metrics
        self._down_until = 0.0
        self._degraded = False

    def _available(self) -> bool:
        return time.monotonic() >= self._down_until

    def _failed(self, exc: Exception) -> None:
        self._metrics.cache_errors.inc()
        self._down_until = time.monotonic() + self._retry_s
        if not self._degraded:
            self._degraded = True
            log.warning("redis unreachable, bypassing the cache", extra={"error": repr(exc)})

    def _succeeded(self) -> None:
        if self._degraded:
            self._degraded = False
            log.info("redis reachable again, cache restored")

    async def get_many(self, keys: Sequence[str]) -> list[bytes | None]:
        if not keys:
            return []
        if self._available():
            try:
                values = cast(list[bytes | None], await self._redis.mget(keys))
            except (RedisError, OSError) as exc:
                self._failed(exc)
            else:
                self._succeeded()
                return values
        self._metrics.cache_bypassed.inc(len(keys))
        return [None] * len(keys)

    async def set_many(self, entries: Mapping[str, tuple[bytes, float]]) -> None:
        if not entries or not self._available():
            return
        try:
            async with self._redis.pipeline(transaction=False) as pipe:
                for key, (value, ttl_s) in entries.items():
                    pipe.set(key, value, px=max(1, int(ttl_s * 1000)))
                await pipe.execute()
        except (RedisError, OSError) as exc:
            self._failed(exc)
        else:
            self._succeeded()

    async def health(self) -> str:
        try:
            await self._redis.ping()
        except (RedisError, OSError) as exc:
            self._failed(exc)
            return "degraded"
        self._down_until = 0.0
        self._succeeded()
        return "ok"

    async def close(self) -> None:
        await self._redis.aclose()
