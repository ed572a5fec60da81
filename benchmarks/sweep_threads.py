"""A sweep's wall time with torch's default threads and with each process's share.

A two-process sweep of short PPO runs on BabyAI-GoToObj (like ``configs/short.yaml``: the
baseline and oracle hints at f=5, two seeds, 8 envs), run three times on one machine:
with each process's share of the cores (``torch_threads`` unset, the default), with torch's
own default of one thread per core in every process (``torch_threads: 0``, the old
behaviour), and with the share again, so that drift shows. Prints the times and writes
them into BENCHMARKS.md.

    python benchmarks/sweep_threads.py [--frames 16384]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks.report import machine, update_section  # noqa: E402
from rl_trainer.running import threads  # noqa: E402
from rl_trainer.running.sweep import sweep  # noqa: E402

PROCESSES = 2
METHODS = (
    "  - {name: baseline, hints: none}\n  - {name: oracle f=5, hints: oracle, hint_every: 5}\n"
)


def timed_sweep(frames: int, torch_threads: int | None, out: Path) -> float:
    config = out / "sweep.yaml"
    threads_line = "" if torch_threads is None else f"torch_threads: {torch_threads}\n"
    config.write_text(
        f"out: {out / 'runs'}\nalgo: ppo\nframes: {frames}\nn_envs: 8\n"
        f"processes: {PROCESSES}\nseeds: [0, 1]\nenvs: [BabyAI-GoToObj-v0]\n"
        f"{threads_line}plot: false\nmethods:\n{METHODS}"
    )
    started = time.perf_counter()
    sweep(config)
    return time.perf_counter() - started


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"{one:.2f} (1 min), {five:.2f} (5 min)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=16_384)
    parser.add_argument("--no-write", action="store_true", help="print only")
    cli = parser.parse_args()
    load_before = load()
    cases: list[tuple[str, float]] = []
    share = threads.share(PROCESSES)
    for label, torch_threads in (
        (f"share: {share} thread(s) per process (default)", None),
        (f"torch's default: {threads.available_cores()} per process (before the fix)", 0),
        (f"share again: {share} thread(s) per process", None),
    ):
        with tempfile.TemporaryDirectory(prefix="hintrl-sweep-threads-") as out:
            cases.append((label, timed_sweep(cli.frames, torch_threads, Path(out))))
        print(f"{label}: {cases[-1][1]:.1f} s")
    shared = (cases[0][1] + cases[2][1]) / 2
    lines = ["| torch threads | sweep wall s | vs share (mean of both) |", "|---|---:|---:|"]
    lines += [f"| {label} | {wall:.1f} | {wall / shared:.2f} |" for label, wall in cases]
    body = "\n\n".join(
        [
            machine(),
            f"Command: `python benchmarks/sweep_threads.py --frames {cli.frames}`: a sweep of "
            f"4 PPO runs of {cli.frames:,} frames (BabyAI-GoToObj, baseline and oracle f=5, "
            f"seeds 0 and 1, 8 DummyVecEnv envs) over {PROCESSES} processes. Load average "
            f"before: {load_before}; after: {load()} (other work on the machine shows here).",
            "\n".join(lines),
        ]
    )
    print(body)
    if not cli.no_write:
        update_section(ROOT / "BENCHMARKS.md", "sweep-threads", "Sweep: torch threads", body)


if __name__ == "__main__":
    main()
