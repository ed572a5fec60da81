"""Model backends: hints/s and latency of the embedded model, against llama.cpp's server.

- transformers (in-process, the embedded Gemma 3 270M, float32 on the CPU) at batches of
  1, 8 and 32, with the static prompt prefix's KV cache reused and without;
- llama.cpp's OpenAI-compatible server (``pip install 'hintrl[peer]'``) with the same GGUF
  and the same prompts, through the openai backend (a GBNF grammar holds the answer to the
  actions), one request at a time and 8 in flight; skipped when it is not installed;
- start-up: ``hint-server --backend transformers`` to ``/readyz`` 200 with the converted
  model already in its cache folder.

Prompts are distinct BabyAI-GoToObj states visited by the BabyAI bot, ascii encoding,
zero-shot, primitive actions. Prints a table and writes it into BENCHMARKS.md.

    python benchmarks/backends.py [--seconds 8]
"""

from __future__ import annotations

import argparse
import asyncio
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import httpx
from pydantic import TypeAdapter

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks.report import machine, update_section  # noqa: E402
from hint_server.backends.base import Backend, BackendRequest  # noqa: E402
from hint_server.backends.model_store import resolve  # noqa: E402
from hint_server.backends.openai import OpenAIBackend  # noqa: E402
from hint_server.backends.transformers import TransformersBackend  # noqa: E402
from hint_server.prompts import render  # noqa: E402
from hint_server.settings import AnswerConstraint, Settings  # noqa: E402
from hintrl_schemas import DOMAINS, HintRequest  # noqa: E402
from rl_trainer.core.local_server import free_port  # noqa: E402
from rl_trainer.domains.minigrid.evaluate import bot_visits  # noqa: E402
from tests.peers import llama_cpp_installed, llama_cpp_server  # noqa: E402

TARGET = (
    "Target: the embedded backend at batch 8 or more answers at least as many hints/s as "
    "llama.cpp's server does."
)


@dataclass(frozen=True)
class Result:
    backend: str
    case: str
    batch: int
    hints: int
    seconds: float
    batch_latency_s: float

    @property
    def hints_per_s(self) -> float:
        return self.hints / self.seconds


def prompts(n: int) -> list[BackendRequest]:
    spec = DOMAINS["minigrid"]
    single: TypeAdapter[HintRequest] = TypeAdapter(HintRequest)
    visits = bot_visits("BabyAI-GoToObj-v0", seeds=range(max(1, n // 6)), max_states=8, history=4)
    seen: dict[str, BackendRequest] = {}
    for visit in visits:
        request = single.validate_python(visit.request)
        rendered = render(spec, request)
        seen.setdefault(rendered.suffix, BackendRequest(request, spec, rendered))
    return list(seen.values())[:n]


async def measure(
    backend: Backend,
    name: str,
    case: str,
    pool: Sequence[BackendRequest],
    batch: int,
    seconds: float,
) -> Result:
    await backend.propose(pool[:batch])  # warm-up: first-call costs, the prefix's KV cache
    done, batches, started, offset = 0, 0, time.perf_counter(), batch
    while time.perf_counter() - started < seconds or batches < 2:
        chunk = [pool[(offset + i) % len(pool)] for i in range(batch)]
        offset += batch
        await backend.propose(chunk)
        done += batch
        batches += 1
    elapsed = time.perf_counter() - started
    result = Result(name, case, batch, done, elapsed, elapsed / batches)
    print(f"{name:12} {case:16} batch {batch:3}: {result.hints_per_s:6.2f} hints/s")
    return result


async def transformers_results(pool: Sequence[BackendRequest], seconds: float) -> list[Result]:
    backend = TransformersBackend(cache_dir=Settings().model_cache_dir)
    await backend.start()
    results = []
    for reuse in (True, False):
        backend.prefix_reuse = reuse
        case = "prefix reused" if reuse else "no prefix reuse"
        for batch in (1, 8, 32):
            results.append(await measure(backend, "transformers", case, pool, batch, seconds))
    await backend.close()
    return results


async def llama_cpp_results(
    url: str, pool: Sequence[BackendRequest], seconds: float
) -> list[Result]:
    backend = OpenAIBackend(base_url=url, constraint=AnswerConstraint.grammar, timeout_s=300)
    try:
        await backend.start()
        return [
            await measure(backend, "llama.cpp", "server, grammar", pool, batch, seconds)
            for batch in (1, 8)
        ]
    finally:
        await backend.close()


def ready_seconds() -> float:
    port = free_port()
    started = time.perf_counter()
    server = subprocess.Popen(
        [sys.executable, "-m", "hint_server.cli", "--backend", "transformers", "--port", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        while True:
            try:
                if httpx.get(f"http://127.0.0.1:{port}/readyz", timeout=1).status_code == 200:
                    return time.perf_counter() - started
            except httpx.TransportError:
                pass
            if server.poll() is not None:
                raise RuntimeError("hint-server exited")
            time.sleep(0.1)
    finally:
        server.terminate()
        server.wait(timeout=30)


def table(results: Sequence[Result]) -> str:
    lines = [
        "| backend | case | batch | hints/s | s per batch | ms per hint |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for r in results:
        lines.append(
            f"| {r.backend} | {r.case} | {r.batch} | {r.hints_per_s:.2f} "
            f"| {r.batch_latency_s:.2f} | {1000 / r.hints_per_s:.0f} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=8.0, help="per case, at least")
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args()
    pool = prompts(96)
    ready = ready_seconds()
    print(f"hint-server --backend transformers ready in {ready:.1f} s")
    results = asyncio.run(transformers_results(pool, args.seconds))
    peer = llama_cpp_installed()
    if peer:
        with llama_cpp_server(resolve(None).path) as url:
            results += asyncio.run(llama_cpp_results(url, pool, args.seconds))
    tokens = TransformersBackend(cache_dir=Settings().model_cache_dir)
    asyncio.run(tokens.start())
    counts = [tokens.count_tokens(p.prompt.text) or 0 for p in pool if p.prompt]
    body = "\n\n".join(
        [
            machine(),
            f"Command: `python benchmarks/backends.py --seconds {args.seconds:g}`; "
            f"{len(pool)} distinct BabyAI-GoToObj bot states, ascii, zero-shot, primitive; "
            f"prompts of {min(counts)} to {max(counts)} tokens (Gemma's tokenizer), "
            "torch with 2 threads, float32.",
            table(results),
            (
                "llama.cpp: `llama-cpp-python[server]` built with "
                '`CMAKE_ARGS="-DGGML_NATIVE=OFF -DGGML_AVX512=OFF -DGGML_AMX_INT8=OFF '
                '-DGGML_AMX_TILE=OFF"`, default settings (one slot, so requests in flight '
                "queue), same GGUF."
                if peer
                else "llama.cpp's server is not installed here: no comparison in this run."
            ),
            f"Start-up: `hint-server --backend transformers` answered `/readyz` 200 after "
            f"{ready:.1f} s, the converted model already in `~/.cache/hintrl/models` (the "
            "first start converts the GGUF once: about a minute here).",
            TARGET,
        ]
    )
    print(body)
    if not args.no_write:
        update_section(ROOT / "BENCHMARKS.md", "backends", "Model backends", body)


if __name__ == "__main__":
    main()
