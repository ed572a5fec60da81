"""A hint server of our own, for when the user names none: started, awaited, stopped.

It runs the ``hint-server`` command in its own process group on a free loopback port, with
the server's own defaults (the embedded model, an in-process cache) unless told otherwise.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import httpx


class ServerDidNotStart(RuntimeError):
    pass


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def local_server_args(
    backend: str | None,
    torch_threads: int | None = None,
    adapter: Path | None = None,
    *,
    student: bool = False,
    student_min_confidence: float | None = None,
    student_dir: Path | None = None,
) -> list[str]:
    """Flags for a local server: its backend, its share of the cores when it shares them
    with trainers (unset: the server's own default), a LoRA adapter to serve, and its
    student (``--student``; the confidence and the folder it is saved in and taken up from
    only with it: the server's defaults otherwise)."""
    args = ["--backend", backend] if backend else []
    if torch_threads:
        args += ["--torch-threads", str(torch_threads)]
    if adapter is not None:
        args += ["--adapter", str(adapter)]
    if student:
        args.append("--student")
        if student_min_confidence is not None:
            args += ["--student-min-confidence", str(student_min_confidence)]
        if student_dir is not None:
            args += ["--student-dir", str(student_dir)]
    return args


@dataclass(frozen=True)
class LocalServer:
    url: str
    pid: int


@contextlib.contextmanager
def local_hint_server(args: Sequence[str] = (), *, ready_timeout_s: float = 600) -> Iterator[str]:
    """The base URL of a ready local hint server, stopped when the block ends.

    ``ready_timeout_s`` covers a first start that converts the embedded model (a minute).
    """
    with local_hint_server_process(args, ready_timeout_s=ready_timeout_s) as server:
        yield server.url


@contextlib.contextmanager
def local_hint_server_process(
    args: Sequence[str] = (), *, ready_timeout_s: float = 600
) -> Iterator[LocalServer]:
    """``local_hint_server``, also telling the process id (to watch its memory, say)."""
    port = free_port()
    log = tempfile.NamedTemporaryFile(prefix="hint-server-", suffix=".log", delete=False)  # noqa: SIM115 - kept for the user
    process = subprocess.Popen(
        [sys.executable, "-m", "hint_server.cli", "--port", str(port), *args],
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    url = f"http://127.0.0.1:{port}"
    # The server reads HINT_API_KEY from the environment it inherits: its /readyz then
    # wants the key too.
    key = os.environ.get("HINT_API_KEY")
    headers = {"authorization": f"Bearer {key}"} if key else {}
    try:
        deadline = time.monotonic() + ready_timeout_s
        while True:
            with contextlib.suppress(httpx.TransportError):
                if httpx.get(f"{url}/readyz", headers=headers, timeout=1).status_code == 200:
                    break
            if process.poll() is not None or time.monotonic() > deadline:
                raise ServerDidNotStart(
                    f"the local hint server did not become ready; see {log.name}"
                )
            time.sleep(0.2)
        yield LocalServer(url, process.pid)
    finally:
        if process.poll() is None:
            process.terminate()
            with contextlib.suppress(subprocess.TimeoutExpired):
                process.wait(timeout=15)
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
        log.close()
