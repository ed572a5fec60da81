"""Model backends: the embedded model's roofline, and hints/s against llama.cpp's server.

The roofline: the embedded Gemma 3 270M (transformers backend, in-process, with the tuned
adapter ``models/minigrid-relative`` merged: it costs what the base model does) at batch 8,

- on distinct BabyAI-GoToObj bot states at the server's default Minigrid options (relative,
  zero-shot, instruction: answers of several tokens), at relative/zero-shot/primitive (the
  adapter's own options: one-token answers), and on the text domain (the BabyAI states told
  as text, the game's commands as answers);
- by the exact path (float32; answers of several tokens in a second pass on a copy of the
  prompt's KV cache) and the fast path (every answer in the prompt's own pass; bfloat16
  products where the CPU has them), at 1 and 2 torch threads;
- in interleaved rounds: every case runs once a round on the same states, so a load that
  comes and goes on this shared machine falls on all of them alike.

Each case reports hints/s, the tokens its passes computed per hint (padding included, the
reused static prefix not), the positions scored through the output layer, GFLOP per hint
(2 x decoder parameters x tokens + 2 x vocabulary x width x scored positions; attention's
own products left out), the GFLOP/s achieved, against the cores' own matrix-product peak
(torch, 1024 x 1024 products at the same threads and type, measured each round), and where
the time went: the prefix's KV copy, the decoder's forward, the answers' scoring, the rest.
"cores busy" is the process's CPU time over the wall time (what the shared machine let it
have); "hints per CPU-s" and "GFLOP per CPU-s" are per second of that CPU time, against the
products' own rate per CPU second: figures the load moves less than the wall clock's. A
torch thread that waits for its partner spins on its CPU, so that waste counts.

Then llama.cpp's OpenAI-compatible server (``pip install 'hintrl[peer]'``) on the same GGUF
through the openai backend, when installed, and the server's start-up time.

    python benchmarks/backends.py [--rounds 3] [--threads 1 2]
"""

from __future__ import annotations

import argparse
import asyncio
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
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
from rl_trainer.domains.base import wire_request  # noqa: E402
from rl_trainer.domains.minigrid.evaluate import bot_visits  # noqa: E402
from rl_trainer.domains.text import TextEnvOptions  # noqa: E402
from rl_trainer.domains.text.evaluate import oracle_states  # noqa: E402
from tests.peers import llama_cpp_installed, llama_cpp_server  # noqa: E402

ADAPTER = ROOT / "models" / "minigrid-relative"
BATCH = 8
TEXT_BABYAI = "rl_trainer.domains.text.babyai"
TARGET = (
    "Target: at least 10 hints/s at batch 8 at the default Minigrid options with the tuned "
    "adapter, at 60% or more of the measured matrix-product peak of the kernels used."
)
single: TypeAdapter[HintRequest] = TypeAdapter(HintRequest)


@dataclass(frozen=True)
class Route:
    name: str
    fast: bool
    precision: str


EXACT = Route("exact", fast=False, precision="float32")
FAST32 = Route("fast, float32", fast=True, precision="float32")
FAST = Route("fast", fast=True, precision="auto")


@dataclass
class Case:
    pool: str
    path: Route
    threads: int
    workers: int = 1
    hints: int = 0
    seconds: float = 0.0
    cpu_s: float = 0.0
    tokens: int = 0
    scored: int = 0
    prefix_copy_s: float = 0.0
    forward_s: float = 0.0
    scoring_s: float = 0.0
    batch_s: list[float] = field(default_factory=list)


def requests_of(domain: str, raw: Sequence[dict[str, object]]) -> list[BackendRequest]:
    spec = DOMAINS[domain]
    seen: dict[str, BackendRequest] = {}
    for item in raw:
        request = single.validate_python(item)
        rendered = render(spec, request)
        seen.setdefault(rendered.suffix, BackendRequest(request, spec, rendered))
    return list(seen.values())


def minigrid_pool(n: int, options: dict[str, str] | None = None) -> list[BackendRequest]:
    visits = bot_visits("BabyAI-GoToObj-v0", seeds=range(max(1, n // 6)), max_states=8, history=4)
    raw = []
    for visit in visits:
        request = dict(visit.request)
        if options:
            request["options"] = options
        raw.append(request)
    return requests_of("minigrid", raw)[:n]


def text_pool(n: int) -> list[BackendRequest]:
    options = TextEnvOptions(
        text_describer=f"{TEXT_BABYAI}:describe", text_actions=f"{TEXT_BABYAI}:COMMANDS"
    )
    states = oracle_states(
        (f"{TEXT_BABYAI}:go_to_obj",), tuple(range(max(1, n // 6))), 8, 4, options
    )
    raw = [wire_request("text", v.state, v.goal, history=v.history) for v in states]
    return requests_of("text", raw)[:n]


def peak_gflops(
    dtype_name: str, threads: int, workers: int = 1, n: int = 1024, repeats: int = 8
) -> tuple[float, float]:
    """The cores' own matrix-product rate: ``repeats`` n x n products on ``threads`` torch
    threads, or on ``workers`` single-threaded ones at once (as the fast path's workers
    run). Two figures: the best product's rate by the wall clock, and all products' rate
    per second of the process's CPU time (what a core does while it has the core, which a
    shared machine's load moves less)."""
    import torch

    torch.set_num_threads(threads)
    dtype = getattr(torch, dtype_name)
    a, b = torch.randn(n, n).to(dtype), torch.randn(n, n).to(dtype)
    a @ b

    def products(_: int) -> float:
        best = float("inf")
        for _ in range(repeats):
            started = time.perf_counter()
            a @ b
            best = min(best, time.perf_counter() - started)
        return 2 * n**3 / best / 1e9

    cpu, started = time.process_time(), time.perf_counter()
    if workers == 1:
        wall = products(0)
    else:  # all workers' products over the time they took together
        with ThreadPoolExecutor(workers) as pool:
            list(pool.map(products, range(workers)))
        wall = 2 * n**3 * repeats * workers / (time.perf_counter() - started) / 1e9
    cpu = time.process_time() - cpu
    return wall, 2 * n**3 * repeats * workers / cpu / 1e9


def run_round(
    backend: TransformersBackend,
    cases: Sequence[Case],
    pools: dict[str, list[BackendRequest]],
    offset: int,
    record: bool,
) -> None:
    import torch

    for case in cases:
        pool = pools[case.pool]
        batch = [pool[(offset + i) % len(pool)] for i in range(BATCH)]
        torch.set_num_threads(case.threads)
        backend.fast, backend.precision = case.path.fast, case.path.precision
        backend.workers = case.workers
        backend.work.reset()
        started, cpu = time.perf_counter(), time.process_time()
        backend.answer(batch)
        elapsed, cpu = time.perf_counter() - started, time.process_time() - cpu
        if not record:
            continue
        work = backend.work
        case.hints += work.hints
        case.seconds += elapsed
        case.cpu_s += cpu
        case.batch_s.append(elapsed)
        case.tokens += work.tokens
        case.scored += work.scored
        case.prefix_copy_s += work.prefix_copy_s
        case.forward_s += work.forward_s
        case.scoring_s += work.scoring_s


def roofline(rounds: int, threads: Sequence[int]) -> tuple[str, list[str]]:
    import torch

    backend = TransformersBackend(
        cache_dir=Settings().model_cache_dir, adapter=ADAPTER, threads=max(threads)
    )
    asyncio.run(backend.start())
    pools = {
        "minigrid, defaults": minigrid_pool(96),
        "minigrid, primitive": minigrid_pool(96, {"abstraction": "primitive"}),
        "text": text_pool(96),
    }
    paths = [EXACT, FAST32, FAST] if backend._native_bf16 else [EXACT, FAST]
    cases = [Case("minigrid, defaults", EXACT, t) for t in threads]
    cases += [Case("minigrid, defaults", p, min(threads)) for p in paths if p is not EXACT]
    cases += [Case("minigrid, defaults", FAST, t) for t in threads if t > min(threads)]
    # The fast path's default on a CPU: the batch split over single-threaded workers.
    cases += [Case("minigrid, defaults", FAST, 1, t) for t in threads if t > 1]
    best = max(threads)
    others = [pool for pool in pools if pool != "minigrid, defaults"]
    cases += [Case(pool, EXACT, best) for pool in others]
    cases += [Case(pool, FAST, 1, best) for pool in others]
    decoder = backend._decoder
    body = sum(p.numel() for p in decoder.layers.parameters())
    head = backend._head.weight.numel()
    peaks: dict[tuple[str, int, int], list[tuple[float, float]]] = {}
    loads = [os.getloadavg()]
    run_round(backend, cases, pools, 0, record=False)  # first calls, prefixes' KV
    for r in range(rounds):
        for t, w in {(c.threads, c.workers) for c in cases}:
            for dtype in ("float32", "bfloat16"):
                peaks.setdefault((dtype, t, w), []).append(peak_gflops(dtype, t, w))
        run_round(backend, cases, pools, BATCH * (r + 1), record=True)
        loads.append(os.getloadavg())
        print(f"round {r + 1}/{rounds} done, load average {loads[-1][0]:.1f}", flush=True)
    torch.set_num_threads(max(threads))
    peak = {key: statistics.median(w for w, _ in v) for key, v in peaks.items()}
    peak_cpu = {key: statistics.median(c for _, c in v) for key, v in peaks.items()}
    # Every case against the exact path at the most threads: the server's default before.
    exact_rate = {
        c.pool: c.hints / c.seconds for c in cases if c.path is EXACT and c.threads == best
    }
    lines = [
        "| states | path | threads | hints/s | × exact | ms per hint | tokens per hint "
        "| scored per hint | GFLOP per hint | GFLOP/s | peak GFLOP/s | % of peak "
        "| cores busy | hints per CPU-s | GFLOP per CPU-s | peak per CPU-s | % of peak per CPU-s "
        "| prefix copy | forward | scoring | rest |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
        "---:|---:|---:|",
    ]
    for c in cases:
        rate = c.hints / c.seconds
        gflop = (2 * body * c.tokens + 2 * head * c.scored) / 1e9
        dtype = (
            "bfloat16"
            if c.path.fast and c.path.precision != "float32" and backend._native_bf16
            else "float32"
        )
        top = peak[(dtype, c.threads, c.workers)]
        top_cpu = peak_cpu[(dtype, c.threads, c.workers)]
        achieved = gflop / c.seconds
        # Workers' phases overlap: their summed time, spread over the wall clock they shared.
        phases = c.prefix_copy_s + c.forward_s + c.scoring_s
        rest = max(0.0, c.seconds - phases / c.workers)

        busy = 1 - rest / c.seconds
        split = [100 * x / phases * busy for x in (c.prefix_copy_s, c.forward_s, c.scoring_s)]
        name = c.path.name + (" (bfloat16)" if dtype == "bfloat16" else "")
        threads_text = f"{c.workers} workers × 1" if c.workers > 1 else str(c.threads)
        lines.append(
            f"| {c.pool} | {name} | {threads_text} | {rate:.2f} "
            f"| {rate / exact_rate[c.pool]:.2f} | {1000 / rate:.0f} "
            f"| {c.tokens / c.hints:.0f} | {c.scored / c.hints:.1f} | {gflop / c.hints:.1f} "
            f"| {achieved:.0f} | {top:.0f} ({dtype}) | {100 * achieved / top:.0f}% "
            f"| {c.cpu_s / c.seconds:.2f} | {c.hints / c.cpu_s:.2f} | {gflop / c.cpu_s:.0f} "
            f"| {top_cpu:.0f} | {100 * gflop / c.cpu_s / top_cpu:.0f}% "
            f"| {split[0]:.0f}% | {split[1]:.0f}% | {split[2]:.0f}% "
            f"| {100 * rest / c.seconds:.0f}% |"
        )
    int8 = int8_check(backend, pools["minigrid, defaults"], 16)
    print(int8, flush=True)
    loads.append(os.getloadavg())
    asyncio.run(backend.close())
    load_text = ", ".join(f"{a:.1f}" for a, _, _ in loads)
    notes = [
        f"Decoder parameters (non-embedding): {body / 1e6:.1f}M; output layer: {head / 1e6:.1f}M "
        f"(the tied embedding, 262,144 × 640). Peaks: "
        + "; ".join(
            f"{d} on {f'{w} single-threaded workers' if w > 1 else f'{t} thread(s)'} "
            f"{v:.0f} GFLOP/s ({peak_cpu[(d, t, w)]:.0f} per CPU-s)"
            for (d, t, w), v in sorted(peak.items())
        )
        + " (1024 × 1024 products, the median over rounds of each round's best product by "
        "the wall clock, and of each round's products per second of CPU time).",
        f"**The machine was shared** (the lead's training runs and other helpers' tests on the "
        f"same 2 cores): the 1-minute load average was {load_text} at the start and after "
        "each round, and after the int8 trial. Absolute figures move with that load; the "
        "ratios, measured in the same rounds on the same states, are the comparison.",
    ]
    return "\n".join(lines), [*notes, int8]


def int8_check(backend: TransformersBackend, pool: Sequence[BackendRequest], n: int) -> str:
    """torch's dynamic int8 quantization of every linear layer (``quantize_dynamic``: int8
    weights, activations quantized per tensor at run time), tried as the issue suggests: its
    answers and time on ``n`` states against float32's, both by the exact path, on one
    thread, interleaved by batch."""
    import copy

    import torch

    torch.set_num_threads(1)
    quantized = torch.ao.quantization.quantize_dynamic(  # type: ignore[no-untyped-call]
        copy.deepcopy(backend._model), {torch.nn.Linear}, dtype=torch.qint8
    )
    int8 = TransformersBackend.from_loaded(
        quantized, backend._tokenizer, model_id=backend.model_id + "+int8"
    )
    int8.fast = False  # its layers have no float weight for the fast path's own products
    backend.fast, backend.precision, backend.workers = False, "float32", 1
    states = list(pool[:n])
    seconds = {"float32": 0.0, "int8": 0.0}
    answers: dict[str, list[str]] = {"float32": [], "int8": []}
    int8.answer(states[:1])
    for start in range(0, len(states), BATCH):
        batch = states[start : start + BATCH]
        for name, which in (("float32", backend), ("int8", int8)):
            began = time.perf_counter()
            answers[name] += [a.text for a in which.answer(batch)]
            seconds[name] += time.perf_counter() - began
    same = sum(a == b for a, b in zip(answers["float32"], answers["int8"], strict=True))
    return (
        f"int8 (`torch.ao.quantization.quantize_dynamic` on every `nn.Linear`, the exact "
        f"path, 1 thread, the same {len(states)} default-option states): "
        f"{len(states) / seconds['int8']:.2f} hints/s against float32's "
        f"{len(states) / seconds['float32']:.2f} ({seconds['float32'] / seconds['int8']:.2f}×); "
        f"the same answer as float32 on {same} of {len(states)} "
        f"({100 * same / len(states):.0f}%; the gate asks 97%)."
    )


def gate_rows(runs: Sequence[Sequence[str]]) -> str:
    """The agreement gate from ``hint-eval`` runs of the exact and the fast path on the same
    states (each run's ``hint_eval_states.csv``): per variant, the share of states where the
    two give the same hint, and each one's agreement with the bot."""
    import csv

    lines = [
        "| model | variant | states | same hint as exact | exact agrees with bot "
        "| fast agrees with bot | difference (points) |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for label, exact_dir, fast_dir in runs:
        found = []
        for folder in (exact_dir, fast_dir):
            with (Path(folder) / "hint_eval_states.csv").open() as f:
                found.append(
                    {
                        (
                            r["encoding"],
                            r["prompting"],
                            r["abstraction"],
                            r["env"],
                            r["seed"],
                            r["step"],
                        ): r
                        for r in csv.DictReader(f)
                    }
                )
        exact, fast = found
        if exact.keys() != fast.keys():
            raise SystemExit(f"{label}: the two runs asked about different states")
        for variant in sorted({k[:3] for k in exact}):
            keys = [k for k in exact if k[:3] == variant]
            same = sum(exact[k]["hint"] == fast[k]["hint"] for k in keys)
            agree = [sum(run[k]["agree"] == "1" for k in keys) for run in (exact, fast)]
            n = len(keys)
            lines.append(
                f"| {label} | {'/'.join(variant)} | {n} | {100 * same / n:.1f}% "
                f"| {100 * agree[0] / n:.1f}% | {100 * agree[1] / n:.1f}% "
                f"| {100 * (agree[1] - agree[0]) / n:+.1f} |"
            )
    return "\n".join(lines)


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


def ready_seconds(fast: bool) -> float:
    port = free_port()
    started = time.perf_counter()
    server = subprocess.Popen(
        [sys.executable, "-m", "hint_server.cli", "--backend", "transformers", "--port", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ, "HINT_EMBEDDED_FAST": str(fast).lower()},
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
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds of batch 8")
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--seconds", type=float, default=8.0, help="llama.cpp: per case")
    parser.add_argument("--no-startup", action="store_true", help="skip the start-up time")
    parser.add_argument("--no-write", action="store_true", help="print only")
    parser.add_argument(
        "--gate",
        nargs=3,
        action="append",
        default=[],
        metavar=("LABEL", "EXACT_DIR", "FAST_DIR"),
        help="hint-eval --out folders of the exact and the fast path on the same states",
    )
    parser.add_argument(
        "--gate-command", default="", help="the hint-eval command the gate runs were made with"
    )
    args = parser.parse_args()
    threads = sorted(set(args.threads))
    rows, notes = roofline(args.rounds, threads)
    print(rows)
    sections = [
        machine(),
        f"Command: `python benchmarks/backends.py --rounds {args.rounds} --threads "
        f"{' '.join(map(str, threads))}`; batches of {BATCH} distinct states, each case once "
        f"a round on the same states, {args.rounds} rounds after one unmeasured.",
        "### Roofline of the embedded model",
        rows,
        *notes,
    ]
    if args.gate:
        sections += [
            "### The fast path's answers against the exact path's",
            "On hint-eval's held-out states (the bot's, seeds 100 to 105), the fast path must "
            "give the exact path's hint on at least 97% of them and agree with the bot within "
            "1 point of it.",
            gate_rows(args.gate),
        ]
        if args.gate_command:
            sections.append(f"Runs: {args.gate_command}")
    peer = llama_cpp_installed()
    if peer:
        pool = minigrid_pool(96)
        with llama_cpp_server(resolve(None).path) as url:
            results = asyncio.run(llama_cpp_results(url, pool, args.seconds))
        sections += [
            "### llama.cpp's server",
            table(results),
            "llama.cpp: `llama-cpp-python[server]` built with "
            '`CMAKE_ARGS="-DGGML_NATIVE=OFF -DGGML_AVX512=OFF -DGGML_AMX_INT8=OFF '
            '-DGGML_AMX_TILE=OFF"`, default settings (one slot, so requests in flight '
            "queue), same GGUF, same default-option prompts.",
        ]
    else:
        sections.append("llama.cpp's server is not installed here: no comparison in this run.")
    if not args.no_startup:
        exact, fast = ready_seconds(fast=False), ready_seconds(fast=True)
        sections.append(
            f"Start-up: `hint-server --backend transformers` answered `/readyz` 200 after "
            f"{fast:.1f} s (with `HINT_EMBEDDED_FAST=false`, just before: {exact:.1f} s; load "
            f"average {os.getloadavg()[0]:.1f}), the converted model already in "
            "`~/.cache/hintrl/models` (the first start converts the GGUF once: about a minute "
            "here)."
        )
    sections.append(TARGET)
    body = "\n\n".join(sections)
    print(body)
    if not args.no_write:
        update_section(ROOT / "BENCHMARKS.md", "backends", "Model backends", body)


if __name__ == "__main__":
    main()
