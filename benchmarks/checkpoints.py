"""What checkpoints cost a run: the same PPO run with and without them, in interleaved rounds.

A PPO run on BabyAI-GoToObj (8 envs, no hints, one torch thread, no plot, no withheld-hint
evaluation), once with ``--checkpoint-every`` at its default for the budget and once with
0 (none), alternating which goes first in each round so that a drift of the machine's load
falls on both alike. Frames/s is frames over the run's wall time (``RunResult.wall_s``:
from its envs' creation to its summary). Beside it, the time spent inside the checkpoint
writes themselves, a measure of the overhead that other work on the cores disturbs less.
Prints the figures and writes them into BENCHMARKS.md.

    python benchmarks/checkpoints.py [--frames 100000] [--rounds 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks.report import machine, update_section  # noqa: E402
from rl_trainer.running import checkpoints  # noqa: E402
from rl_trainer.running.run import run_one  # noqa: E402
from rl_trainer.train import TrainArgs  # noqa: E402


@dataclass
class Saves:
    """Times each checkpoint write of the runs made while it is installed."""

    seconds: list[float] = field(default_factory=list)
    sizes: list[int] = field(default_factory=list)

    def install(self) -> None:
        original = checkpoints.RunCheckpoints.save

        def timed(run: checkpoints.RunCheckpoints, model: Any) -> Path:
            started = time.perf_counter()
            path = original(run, model)
            self.seconds.append(time.perf_counter() - started)
            self.sizes.append(path.stat().st_size)
            return path

        checkpoints.RunCheckpoints.save = timed  # type: ignore[method-assign,assignment]


def one_run(frames: int, every: int, out: Path, seed: int) -> float:
    args = TrainArgs(
        env="BabyAI-GoToObj-v0",
        algo="ppo",
        frames=frames,
        n_envs=8,
        checkpoint_every=every,
        eval_episodes=0,
        torch_threads=1,
        out=out,
        progress=False,
        plot=False,
    )
    result = run_one(args, seed, None)
    assert result.wall_s is not None
    return frames / result.wall_s


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"{one:.2f} (1 min), {five:.2f} (5 min)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=100_000)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--no-write", action="store_true", help="print only")
    cli = parser.parse_args()
    default = checkpoints.default_every(cli.frames)
    every = default or cli.frames // checkpoints.DEFAULT_SHARE
    load_before = load()
    saves = Saves()
    saves.install()
    with tempfile.TemporaryDirectory(prefix="hintrl-checkpoints-") as out:
        one_run(4_096, 0, Path(out), 0)  # the first run in a process pays for its imports
    fps: dict[str, list[float]] = {"with": [], "without": []}
    for round_ in range(cli.rounds):
        order = ("with", "without") if round_ % 2 == 0 else ("without", "with")
        for case in order:
            with tempfile.TemporaryDirectory(prefix="hintrl-checkpoints-") as out:
                value = one_run(cli.frames, every if case == "with" else 0, Path(out), round_)
            fps[case].append(value)
            print(f"round {round_ + 1} {case:>7} checkpoints: {value:,.0f} frames/s", flush=True)
    with_, without = statistics.mean(fps["with"]), statistics.mean(fps["without"])
    per_run = len(saves.seconds) / cli.rounds
    write_s = statistics.mean(saves.seconds)
    run_s = cli.frames / with_
    rows = [
        "| checkpoints | frames/s, each round | mean frames/s |",
        "|---|---|---:|",
        *(
            f"| {case} | {', '.join(f'{v:,.0f}' for v in fps[case])} | "
            f"{statistics.mean(fps[case]):,.0f} |"
            for case in ("without", "with")
        ),
    ]
    spread = max(max(v) - min(v) for v in fps.values()) / without
    verdict = (
        "within the rounds' spread, so the other work on the cores decides it; the writes' own "
        "time below is the figure to read"
        if abs(with_ / without - 1) < spread
        else "beyond the rounds' spread"
    )
    interval = f"{every:,} frames" + ("" if default else " (5%; no default below 100,000)")
    body = "\n\n".join(
        [
            machine(),
            f"Command: `python benchmarks/checkpoints.py --frames {cli.frames} --rounds "
            f"{cli.rounds}`: PPO on BabyAI-GoToObj, {cli.frames:,} frames, 8 envs, no hints, "
            f"one torch thread, with a checkpoint every {interval} and without, alternating "
            f"which runs first. Load average before: {load_before}; after: {load()} (the "
            "machine is shared with other sessions' work, which shows here).",
            "\n".join(rows),
            f"Frames/s with checkpoints: {with_ / without - 1:+.1%} against without, "
            f"{verdict} ({spread:.0%} of the mean without). The writes themselves: "
            f"{per_run:.0f} checkpoints a run of "
            f"{statistics.mean(saves.sizes) / 1e6:.2f} MB each, {1000 * write_s:.0f} ms each "
            f"(mean; {1000 * max(saves.seconds):.0f} ms at most): "
            f"{per_run * write_s / run_s:.2%} of a run's {run_s:.0f} s with them.",
        ]
    )
    print(body)
    if not cli.no_write:
        update_section(ROOT / "BENCHMARKS.md", "checkpoints", "Checkpoints: their cost", body)


if __name__ == "__main__":
    main()
