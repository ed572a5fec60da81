from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time
from collections.abc import AsyncIterator, Iterator
from typing import Any

import httpx
import pytest
import redis
from asgi_lifespan import LifespanManager

from hint_server.app import create_app
from hint_server.backends import Backend
from hint_server.settings import Settings
from tests.helpers import free_port

SHARED_REDIS = "redis://127.0.0.1:6379/0"
IN_CI = os.environ.get("CI") == "true"


@pytest.fixture(autouse=True)
def _mock_backend_by_default(monkeypatch: pytest.MonkeyPatch) -> None:
    """Servers built in tests (in-process or as processes) use the mock unless told otherwise.

    The product's default is the embedded model; a test that wants it says so.
    """
    monkeypatch.setenv("HINT_BACKEND", "mock")


def _redis_answers(url: str) -> bool:
    try:
        return bool(redis.Redis.from_url(url, socket_connect_timeout=0.5).ping())
    except redis.RedisError:
        return False


@pytest.fixture(scope="session")
def redis_url() -> str:
    """The machine's Redis; CI starts it, so there a missing Redis fails instead of skipping."""
    if not _redis_answers(SHARED_REDIS):
        if IN_CI:
            pytest.fail("Redis is not answering on 127.0.0.1:6379 (.ci/run should start it)")
        pytest.skip("no Redis on 127.0.0.1:6379")
    return SHARED_REDIS


class RedisProcess:
    """A test's own redis-server on a free port, to stop and start without touching others."""

    def __init__(self) -> None:
        binary = shutil.which("redis-server")
        if binary is None:
            if IN_CI:
                pytest.fail("redis-server is not installed")
            pytest.skip("redis-server is not installed")
        self.binary = binary
        self.port = free_port()
        self.url = f"redis://127.0.0.1:{self.port}/0"
        self.dir = tempfile.mkdtemp(prefix="hintrl-redis-")
        self.process: subprocess.Popen[bytes] | None = None

    def start(self) -> None:
        self.process = subprocess.Popen(
            [
                self.binary,
                "--port",
                str(self.port),
                "--bind",
                "127.0.0.1",
                "--save",
                "",
                "--appendonly",
                "no",
                "--dir",
                self.dir,
            ],
            stdout=subprocess.DEVNULL,
        )
        deadline = time.monotonic() + 10
        while not _redis_answers(self.url):
            if time.monotonic() > deadline:
                raise RuntimeError("redis-server did not start")
            time.sleep(0.02)

    def stop(self) -> None:
        if self.process is not None:
            self.process.terminate()
            self.process.wait(timeout=10)
            self.process = None


@pytest.fixture
def redis_process() -> Iterator[RedisProcess]:
    server = RedisProcess()
    server.start()
    try:
        yield server
    finally:
        server.stop()
        shutil.rmtree(server.dir, ignore_errors=True)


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
