"""The README's main job as a new user runs it: on the machine as it is, and beside a CPU hog.

Each run is the README's first command after its install (``rl-trainer train`` with the
embedded model behind a local server the trainer starts and stops), timed from the command's
start to its exit, so the server's start and the warm-up count. Figures per run: the share
of due hints shown, the hint quality against the best constant, the chosen deadline and the
wall time. A hog is ``--hog`` busy processes (pure-Python loops) started beside each run.

    python benchmarks/first_run.py --runs 3            # the idle machine
    python benchmarks/first_run.py --runs 3 --hog 2    # two busy processes beside it
    python benchmarks/first_run.py --pair              # one 16,384-frame run, then two at once

Writes its rows into BENCHMARKS.md (``--no-write`` only prints them).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from benchmarks.report import machine, update_section

MAIN_JOB = [
    "train",
    "--env",
    "BabyAI-GoToObj-v0",
    "--algo",
    "ppo",
    "--hints",
    "llm",
    "--hint-every",
    "5",
    "--n-envs",
    "4",
    "--frames",
    "2048",
]
"""The README's main job, after ``rl-trainer`` (kept in step with README.md by a test)."""

PAIR_JOB = ["train", "--env", "BabyAI-GoToObj-v0", "--frames", "16384"]
"""An unhinted run of its own, for two trainers side by side (the default torch threads)."""

QUIET = ["--no-plot", "--no-progress"]


@dataclass(frozen=True)
class Run:
    wall_s: float
    asked: int
    shown: int
    quality: float | None
    best_constant: float | None
    compared: int
    deadline: str
    load_before: float


def trainer() -> str:
    """The ``rl-trainer`` beside this Python (the venv's), else the one on PATH."""
    beside = Path(sys.executable).with_name("rl-trainer")
    return str(beside) if beside.exists() else "rl-trainer"


@contextmanager
def hog(processes: int) -> Iterator[None]:
    """``processes`` busy loops for as long as the block runs."""
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(processes)]
    try:
        yield
    finally:
        for process in busy:
            process.kill()
            process.wait()


def one_run(job: Sequence[str], out: Path) -> tuple[float, str]:
    started = time.monotonic()
    done = subprocess.run(
        [trainer(), *job, *QUIET, "--out", str(out)], capture_output=True, text=True, check=False
    )
    wall = time.monotonic() - started
    if done.returncode != 0:
        raise SystemExit(f"the run failed ({done.returncode}):\n{done.stdout}\n{done.stderr}")
    return wall, done.stdout + done.stderr


def main_job_run(hog_processes: int) -> Run:
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as out, hog(hog_processes):
        wall, printed = one_run(MAIN_JOB, Path(out))
        summary = json.loads(next(Path(out).rglob("summary.json")).read_text())
    ledger = summary["ledger"]
    quality = summary.get("hint_quality")
    deadline = re.search(r"took ([\d.]+) s .*?deadline[^\n]*?([\d,]+) ?ms", printed)
    return Run(
        wall_s=wall,
        asked=int(ledger["hints"]),
        shown=int(ledger["hints"]) - int(ledger["answers"]["neutral"]),
        quality=None if quality is None else float(quality["matched_oracle"]),
        best_constant=None if quality is None else float(quality["best_constant"]["share"]),
        compared=0 if quality is None else int(quality["shown"]),
        deadline=f"{deadline.group(2)} ms ({deadline.group(1)} s)" if deadline else "?",
        load_before=load_before,
    )


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f}%"


def main_job_table(runs: Sequence[Run], hog_processes: int) -> str:
    rows = [
        "| run | load before | deadline (warm-up batch) | hints shown "
        "| hint quality (always best constant) | compared | wall |",
        "|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for i, run in enumerate(runs, 1):
        rows.append(
            f"| {i} | {run.load_before:.2f} | {run.deadline} | {run.shown} of {run.asked} "
            f"({_pct(run.shown / run.asked if run.asked else None)}) | {_pct(run.quality)} "
            f"({_pct(run.best_constant)}) | {run.compared} | {run.wall_s:.0f} s |"
        )
    condition = (
        f"beside {hog_processes} busy processes (`python -c 'while True: pass'`)"
        if hog_processes
        else "alone on the machine"
    )
    command = "python benchmarks/first_run.py --runs N" + (
        f" --hog {hog_processes}" if hog_processes else ""
    )
    return (
        f"{machine()}\n\nCommand: `{command}`: the README's main job (`rl-trainer "
        f"{' '.join(MAIN_JOB)}`), {condition}, timed from the command's start to its exit "
        "(server start, model load and warm-up included).\n\n" + "\n".join(rows)
    )


def pair_table() -> str:
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as out:
        alone, _ = one_run(PAIR_JOB, Path(out) / "alone")
        started = time.monotonic()
        both = [
            subprocess.Popen(
                [trainer(), *PAIR_JOB, *QUIET, "--out", str(Path(out) / f"pair{i}")],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
            for i in range(2)
        ]
        codes = [process.wait() for process in both]
        pair = time.monotonic() - started
    if any(codes):
        raise SystemExit(f"a run of the pair failed: exit codes {codes}")
    return (
        f"{machine()}\n\nCommand: `python benchmarks/first_run.py --pair`: `rl-trainer "
        f"{' '.join(PAIR_JOB)}` (PPO, no hints, the default torch threads), alone, then two "
        f"at once; load average (1 min) before: {load_before:.2f}.\n\n"
        "| one run | two at once | ratio |\n|---:|---:|---:|\n"
        f"| {alone:.1f} s | {pair:.1f} s | {pair / alone:.2f}x |"
    )


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=3, help="main-job runs")
    parser.add_argument("--hog", type=int, default=0, help="busy processes beside each run")
    parser.add_argument("--pair", action="store_true", help="two trainers at once instead")
    parser.add_argument("--no-write", action="store_true", help="print, do not write")
    args = parser.parse_args(argv)
    if args.pair:
        name, title, body = "first-run-pair", "Two trainers on one machine", pair_table()
    else:
        runs = []
        for i in range(args.runs):
            runs.append(main_job_run(args.hog))
            print(f"run {i + 1}: {runs[-1]}", flush=True)
        name = f"first-run-hog{args.hog}" if args.hog else "first-run-idle"
        title = "The README's main job" + (
            f", beside {args.hog} busy processes" if args.hog else ", alone"
        )
        body = main_job_table(runs, args.hog)
    print(body)
    if not args.no_write:
        update_section(Path("BENCHMARKS.md"), name, title, body)


if __name__ == "__main__":
    main()
