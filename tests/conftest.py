from __future__ import annotations

from collections.abc import AsyncIterator, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from asgi_lifespan import LifespanManager

from hint_server.app import create_app
from hint_server.backends import Backend
from hint_server.settings import Settings
from tests.processes import IN_CI, RedisProcess, redis_answers

SHARED_REDIS = "redis://127.0.0.1:6379/0"

SLOW_SUITES = ("e2e", "fuzz")
"""Folders under tests/ whose every test is slow: each starts real processes (servers,
trainers, Redis) or drives the running server for many examples."""


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Marks the slow suites' tests and the browser's as ``slow``, so that the default run
    (``pytest``: ``-m "not slow"`` in pyproject.toml) leaves them to ``pytest -m slow``."""
    tests = Path(__file__).resolve().parent
    for item in items:
        path = Path(str(item.path))
        suite = path.relative_to(tests).parts[0] if path.is_relative_to(tests) else ""
        if suite in SLOW_SUITES or item.get_closest_marker("browser") is not None:
            item.add_marker(pytest.mark.slow)


@pytest.fixture(autouse=True)
def _mock_backend_by_default(monkeypatch: pytest.MonkeyPatch) -> None:
    """Servers built in tests (in-process or as processes) use the mock unless told otherwise.

    The product's default is the embedded model; a test that wants it says so.
    """
    monkeypatch.setenv("HINT_BACKEND", "mock")


@pytest.fixture(scope="session")
def redis_url() -> str:
    """The machine's Redis; CI starts it, so there a missing Redis fails instead of skipping."""
    if not redis_answers(SHARED_REDIS):
        if IN_CI:
            pytest.fail("Redis is not answering on 127.0.0.1:6379 (.ci/run should start it)")
        pytest.skip("no Redis on 127.0.0.1:6379")
    return SHARED_REDIS


@pytest.fixture
def redis_process() -> Iterator[RedisProcess]:
    server = RedisProcess()
    server.start()
    try:
        yield server
    finally:
        server.remove()


@pytest.fixture
def make_client() -> Any:
    """``async with make_client(settings, backend=...) as client`` runs the app in-process."""
    from contextlib import asynccontextmanager

    @asynccontextmanager
    async def factory(
        settings: Settings | None = None, *, backend: Backend | None = None
    ) -> AsyncIterator[httpx.AsyncClient]:
        app = create_app(settings or Settings(), backend=backend)
        async with LifespanManager(app) as manager:
            transport = httpx.ASGITransport(app=manager.app)
            async with httpx.AsyncClient(transport=transport, base_url="http://hint") as client:
                client.app = app  # type: ignore[attr-defined]
                yield client

    return factory
