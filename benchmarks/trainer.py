"""Trainer throughput: PPO frames/s on BabyAI-GoToObj with 8 envs, with and without hints.

In one run, on one machine, after an untimed warm-up: no hints (first and last, so that
drift shows); oracle hints (the BabyAI bot in every env, every
step); hints from a hint server (mock backend) at f=1 and f=5 with a warm cache: each
server case is trained twice with the same seed against the same server, and the second,
whose states all hit the cache, is the one timed; and a server whose backend takes ten
times the deadline (RELIABILITY.md). The server runs as its own process, as
it would beside a trainer. Prints a table and writes it into BENCHMARKS.md.

    python benchmarks/trainer.py [--frames 16384]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks.report import machine, update_section  # noqa: E402
from rl_trainer.local_server import local_hint_server  # noqa: E402
from rl_trainer.train import TrainArgs, run_one  # noqa: E402

TARGETS = (
    "Targets: hinted / unhinted frames/s at least 0.95 at f=5 and at least 0.90 at f=1. "
    "A hinted vector step waits for one loopback round trip (pooled httpx client, server "
    "on the same two cores). The cadence counts each env's own episode steps, so the envs "
    "fall out of step after their first episodes and at f=5 some env is due at most vector "
    "steps (1 − (4/5)^8 ≈ 83% of them with 8 envs): f=5 costs nearly as many round trips "
    "as f=1."
)


@dataclass(frozen=True)
class Case:
    label: str
    frames_per_s: float
    hint_available: float | None
    cache_hit_ratio: float | None = None
    client_p50_ms: float | None = None


def timed(args: TrainArgs, server: str | None) -> tuple[float, dict[str, object]]:
    started = time.perf_counter()
    result = run_one(args, 0, server)
    return args.frames / (time.perf_counter() - started), result.summary


def hit_ratio(url: str) -> tuple[float, float]:
    text = httpx.get(f"{url}/metrics").text
    counts = {"hit": 0.0, "miss": 0.0}
    for line in text.splitlines():
        for kind in counts:
            if line.startswith(f'hintrl_cache_lookups_total{{result="{kind}"}}'):
                counts[kind] = float(line.split()[-1])
    return counts["hit"], counts["miss"]


def _cell(value: float | None) -> str:
    return "–" if value is None else f"{value:.2f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=16_384)
    parser.add_argument("--no-write", action="store_true", help="print only")
    args_cli = parser.parse_args()
    out = Path(tempfile.mkdtemp(prefix="hintrl-bench-"))
    # Without the hint-quality count, whose oracle (the BabyAI bot in every env) is the
    # "oracle f=1" case's cost: the server cases measure the hint path alone.
    base = TrainArgs(
        frames=args_cli.frames, out=out, progress=False, plot=False, n_envs=8, hint_quality=False
    )
    cases = []
    timed(replace(base, frames=2048, name="warm-up"), None)  # imports, allocator, threads
    fps, summary = timed(replace(base, name="none"), None)
    cases.append(Case("no hints", fps, None))
    print(cases[-1])
    fps, summary = timed(replace(base, hints="oracle", name="oracle"), None)
    cases.append(Case("oracle f=1", fps, summary["hint_available"]))  # type: ignore[arg-type]
    print(cases[-1])
    with local_hint_server(["--backend", "mock"]) as url:
        for k in (1, 5):
            args = replace(base, hints="llm", hint_every=k, deadline_ms=1000)
            timed(replace(args, name=f"server-f{k}-cold"), url)  # fills the cache
            before = hit_ratio(url)
            fps, summary = timed(replace(args, name=f"server-f{k}-warm"), url)
            after = hit_ratio(url)
            hits, misses = after[0] - before[0], after[1] - before[1]
            client = summary["client"]
            assert isinstance(client, dict)
            cases.append(
                Case(
                    f"server f={k} (mock, warm cache)",
                    fps,
                    summary["hint_available"],  # type: ignore[arg-type]
                    hits / max(hits + misses, 1),
                    client["latency_ms_p50"],
                )
            )
            print(cases[-1])
    # A backend ten times slower than the deadline: the client rests it after three late
    # calls, so training should keep nearly the unhinted pace.
    with local_hint_server(["--backend", "mock", "--mock-latency-ms", "1000"]) as url:
        args = replace(base, hints="llm", deadline_ms=100, name="server-slow")
        fps, summary = timed(args, url)
        client = summary["client"]
        assert isinstance(client, dict)
        cases.append(
            Case(
                "server f=1, backend 10× slower than the 100 ms deadline",
                fps,
                summary["hint_available"],  # type: ignore[arg-type]
                None,
                client["latency_ms_p50"],
            )
        )
        print(cases[-1])
    fps, _ = timed(replace(base, name="none-again"), None)
    cases.append(Case("no hints, again at the end", fps, None))
    print(cases[-1])
    # The machine drifts over a run: compare with the mean of the two unhinted runs.
    base_fps = (cases[0].frames_per_s + cases[-1].frames_per_s) / 2
    lines = [
        "| case | frames/s | vs no hints (mean of both) | hint available | cache hits "
        "| request p50 ms |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for c in cases:
        cells = [_cell(c.hint_available), _cell(c.cache_hit_ratio), _cell(c.client_p50_ms)]
        lines.append(
            f"| {c.label} | {c.frames_per_s:,.0f} | {c.frames_per_s / base_fps:.2f} | "
            + " | ".join(cells)
            + " |"
        )
    body = "\n\n".join(
        [
            machine(),
            f"Command: `python benchmarks/trainer.py --frames {args_cli.frames}`; SB3 PPO, "
            "MultiInputPolicy with the Minigrid CNN, 8 DummyVecEnv envs, n_steps 128, "
            "4 epochs; the hint server is `hint-server --backend mock` in its own process "
            "(one worker, in-process cache), reached over loopback by the pooled client; "
            "`--no-hint-quality`, so that no server case runs the bot.",
            "\n".join(lines),
            TARGETS,
        ]
    )
    print(body)
    if not args_cli.no_write:
        update_section(ROOT / "BENCHMARKS.md", "trainer", "Trainer", body)


if __name__ == "__main__":
    main()
