"""Real peer servers for the peer tests and the benchmarks: llama.cpp's OpenAI-compatible one."""

from __future__ import annotations

import contextlib
import importlib.util
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx

from tests.helpers import free_port

LLAMA_CPP_MISSING = (
    "llama.cpp's server is not installed: pip install 'hintrl[peer]' (see pyproject.toml)"
)


def llama_cpp_installed() -> bool:
    return importlib.util.find_spec("llama_cpp") is not None


@contextlib.contextmanager
def llama_cpp_server(gguf: Path, *, ready_timeout_s: float = 120) -> Iterator[str]:
    """The ``/v1`` URL of llama.cpp's server serving ``gguf`` as model ``gemma``."""
    port = free_port()
    process = subprocess.Popen(
        [
            *(sys.executable, "-m", "llama_cpp.server", "--model", str(gguf)),
            *("--port", str(port), "--n_ctx", "2048", "--model_alias", "gemma"),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    url = f"http://127.0.0.1:{port}/v1"
    deadline = time.monotonic() + ready_timeout_s
    try:
        while True:
            with contextlib.suppress(httpx.TransportError):
                if httpx.get(f"{url}/models", timeout=1).status_code == 200:
                    break
            if process.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError("llama.cpp's server did not start")
            time.sleep(0.2)
        yield url
    finally:
        process.terminate()
        process.wait(timeout=15)
