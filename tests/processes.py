"""Real processes for end-to-end tests: a Redis server of the test's own, and helpers."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import httpx
import pytest
import redis

from tests.helpers import free_port

IN_CI = os.environ.get("CI") == "true"


def redis_answers(url: str) -> bool:
    try:
        return bool(redis.Redis.from_url(url, socket_connect_timeout=0.5).ping())
    except redis.RedisError:
        return False


def wait_until(condition: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise TimeoutError(f"{what} within {timeout_s} s")
        time.sleep(0.05)


class RedisProcess:
    """A test's own redis-server on a free port, to stop and start without touching others.

    ``args`` are redis-server flags (a compose service's, say); port, bind address and data
    folder are the test's.
    """

    def __init__(self, args: Sequence[str] = ("--save", "", "--appendonly", "no")) -> None:
        binary = shutil.which("redis-server")
        if binary is None:
            if IN_CI:
                pytest.fail("redis-server is not installed (.ci/run installs it)")
            pytest.skip("redis-server is not installed")
        self.binary = binary
        self.args = list(args)
        self.port = free_port()
        self.url = f"redis://127.0.0.1:{self.port}/0"
        self.dir = tempfile.mkdtemp(prefix="hintrl-redis-")
        self.process: subprocess.Popen[bytes] | None = None

    def answers(self) -> bool:
        return redis_answers(self.url)

    def start(self) -> None:
        self.process = subprocess.Popen(
            [
                self.binary,
                *self.args,
                "--port",
                str(self.port),
                "--bind",
                "127.0.0.1",
                "--dir",
                self.dir,
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        wait_until(self.answers, 10, f"redis-server did not answer on port {self.port}")

    def stop(self) -> None:
        if self.process is not None:
            self.process.terminate()
            self.process.wait(timeout=10)
            self.process = None

    def remove(self) -> None:
        self.stop()
        shutil.rmtree(self.dir, ignore_errors=True)


class ServerProcess:
    """``hint-server`` as a process, ready when this returns; ``restart`` keeps the port."""

    def __init__(
        self, *args: str, env: dict[str, str] | None = None, port: int | None = None
    ) -> None:
        self.args = args
        self.env = env or {}
        key = self.env.get("HINT_API_KEY")
        self.headers = {"authorization": f"Bearer {key}"} if key else {}
        self.port = port or free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.start()

    def start(self) -> None:
        self.process = subprocess.Popen(
            [sys.executable, "-m", "hint_server.cli", "--port", str(self.port), *self.args],
            env={**os.environ, **self.env},
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            start_new_session=True,  # its own process group: workers are stopped with it
        )
        deadline = time.monotonic() + 30
        while True:
            try:
                response = httpx.get(f"{self.url}/readyz", headers=self.headers, timeout=1)
                if response.status_code == 200:
                    return
            except httpx.TransportError:
                pass
            if self.process.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"hint-server did not become ready:\n{self.stop()}")
            time.sleep(0.02)

    def kill(self) -> None:
        """SIGKILL: no drain, no goodbye, as when a machine dies."""
        os.killpg(self.process.pid, signal.SIGKILL)
        self.process.wait(timeout=10)
        self.process.communicate(timeout=10)

    def rss_mb(self) -> float:
        for line in Path(f"/proc/{self.process.pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
        raise RuntimeError("no VmRSS")

    def stop(self) -> str:
        if self.process.poll() is None:
            self.process.terminate()
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.process.wait(timeout=15)
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.process.pid, signal.SIGKILL)
        return self.process.communicate(timeout=15)[0].decode(errors="replace")


def stop_process(process: subprocess.Popen[bytes], timeout_s: float = 15) -> str:
    """SIGTERM, then SIGKILL for the whole process group; what it printed."""
    if process.poll() is None:
        process.terminate()
        with contextlib.suppress(subprocess.TimeoutExpired):
            process.wait(timeout=timeout_s)
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(process.pid, signal.SIGKILL)
    out, _ = process.communicate(timeout=timeout_s)
    return (out or b"").decode(errors="replace")
