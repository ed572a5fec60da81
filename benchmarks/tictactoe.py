"""TicTacToe: does the masked DQN learn against the random opponent, with and without hints?

Trains ``rl-trainer train --domain tictactoe --opponent random --algo dqn`` with oracle
hints and without (the baseline), thesis defaults (36→128→9, Adam 5e-5, γ = 1), for a
frame budget that holds the game budget, then reads each run's ``episodes.csv``: the mean
return over the last 1,000 of its first ``--games`` games (while training, ε = 0.05 by
then) and the first game at which the mean of the last 1,000 reached the target 0.8. The
saved greedy policy then plays 1,000 seeded games against the random opponent as it was
trained (the oracle's hint at every move for the hinted agent). Prints a table and writes
it into BENCHMARKS.md. Not a timed test.

    python benchmarks/tictactoe.py [--games 20000] [--seeds 0 1 2]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks.report import machine, update_section  # noqa: E402
from rl_trainer.algos.masked_dqn import GreedyPolicy  # noqa: E402
from rl_trainer.domains.tictactoe.env import CELLS, TicTacToeEnv  # noqa: E402
from rl_trainer.running.run import run_one  # noqa: E402
from rl_trainer.running.runlog import read_episodes  # noqa: E402
from rl_trainer.running.settings import POLICY_FILE  # noqa: E402
from rl_trainer.train import train_args  # noqa: E402

TARGET = 0.8
WINDOW = 1_000
FRAMES_PER_GAME = 3.6
"""The agent's moves per game against the random opponent, seats drawn (measured: ~3.5)."""
EVAL_GAMES = 1_000


@dataclass(frozen=True)
class Row:
    method: str
    seed: int
    games: int
    last_mean: float
    """Mean return over the last WINDOW of the first ``games`` games."""
    reached_at: int | None
    """The first game at which the mean of the last WINDOW games reached TARGET."""
    greedy: tuple[float, float, float, float]
    """The greedy policy's (mean return, win, draw, loss) over EVAL_GAMES games."""
    seconds: float


def evaluate(policy: GreedyPolicy, hinted: bool) -> tuple[float, float, float, float]:
    env = TicTacToeEnv("random", oracle=hinted)
    returns = []
    for seed in range(EVAL_GAMES):
        obs, info = env.reset(seed=10_000 + seed)  # games the training never saw seeded
        while True:
            shown = dict(obs)
            if hinted:
                shown["hint"] = np.eye(CELLS, dtype=np.float32)[info["oracle_action"]]
                shown["hint_available"] = np.ones(1, dtype=np.float32)
            obs, reward, terminated, _, info = env.step(policy.act(shown, info["action_mask"]))
            if terminated:
                returns.append(reward)
                break
    r = np.array(returns)
    return float(r.mean()), float(np.mean(r > 0)), float(np.mean(r == 0)), float(np.mean(r < 0))


def run(hints: str, seed: int, games: int, out: Path) -> Row:
    args = train_args(
        domain="tictactoe",
        opponent="random",
        algo="dqn",
        hints=hints,
        frames=int(games * FRAMES_PER_GAME),
        n_envs=8,
        out=out,
        progress=False,
        plot=False,
        torch_threads=1,  # a 36→128→9 network: more threads only wait for each other
    )
    started = time.perf_counter()
    result = run_one(args, seed, None)
    seconds = time.perf_counter() - started
    returns = np.array(
        [e.episode_return for e in read_episodes(result.run_dir / "episodes.csv")][:games]
    )
    rolling = np.convolve(returns, np.ones(WINDOW) / WINDOW, mode="valid")
    reached = np.flatnonzero(rolling >= TARGET)
    policy = GreedyPolicy.load(result.run_dir / POLICY_FILE)
    return Row(
        method="baseline (no hints)" if hints == "none" else f"{hints} hints, f=1",
        seed=seed,
        games=len(returns),
        last_mean=float(returns[-WINDOW:].mean()),
        reached_at=int(reached[0]) + WINDOW if len(reached) else None,
        greedy=evaluate(policy, hinted=hints != "none"),
        seconds=seconds,
    )


def table(rows: list[Row]) -> str:
    lines = [
        f"| method | seed | games | mean return, last {WINDOW:,} of them | game where the "
        f"last {WINDOW:,} first reached {TARGET} | greedy: mean return | win / draw / loss % "
        "| s |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        mean, win, draw, loss = r.greedy
        reached = f"{r.reached_at:,}" if r.reached_at is not None else "never"
        lines.append(
            f"| {r.method} | {r.seed} | {r.games:,} | {r.last_mean:.3f} | {reached} "
            f"| {mean:.3f} | {win * 100:.1f} / {draw * 100:.1f} / {loss * 100:.1f} "
            f"| {r.seconds:.0f} |"
        )
    for method in dict.fromkeys(r.method for r in rows):
        means = [r.last_mean for r in rows if r.method == method]
        spread = f" ± {statistics.stdev(means):.3f}" if len(means) > 1 else ""
        lines.append(
            f"| **{method}: mean over seeds** | | | {statistics.mean(means):.3f}{spread} | | | | |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--games", type=int, default=20_000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--no-write", action="store_true", help="do not touch BENCHMARKS.md")
    cli = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as out:
        for hints in ("oracle", "none"):
            for seed in cli.seeds:
                rows.append(run(hints, seed, cli.games, Path(out)))
                print(rows[-1], flush=True)
    text = table(rows)
    print(text)
    if cli.no_write:
        return
    seeds = " ".join(map(str, cli.seeds))
    body = (
        f"{machine()}\n\n"
        f"`python benchmarks/tictactoe.py --games {cli.games} --seeds {seeds}`: for each seed, "
        f"`rl-trainer train --domain tictactoe --opponent random --algo dqn --hints oracle` "
        f"and `--hints none`, {int(cli.games * FRAMES_PER_GAME):,} frames (8 envs, one torch "
        f"thread), the thesis's network and optimiser (36→128→9 plus the 10 hint values, "
        f"Adam 5e-5, γ = 1), ε from 1 to 0.05 over the first half. The target: a mean "
        f"return of at least {TARGET} against the random opponent within {cli.games:,} games. "
        f"The first columns are the training games themselves (exploring, ε = 0.05); "
        f"*greedy* is the saved policy over {EVAL_GAMES:,} new seeded games, with the "
        f"oracle's hint at every move for the hinted agent as in its training.\n\n"
        f"{text}\n"
    )
    update_section(ROOT / "BENCHMARKS.md", "tictactoe", "TicTacToe: the masked DQN", body)


if __name__ == "__main__":
    main()
