"""The README's one picture, learning curves with hints against without, from committed runs.

    python docs/gen_readme_figure.py            # writes docs/hints-vs-none.png

Two panels, each from finished runs under ``results/`` (3 seeds each, PPO, this project's
2-core CPU): GoToObj with the embedded LLM's hints (the tuned adapter, answered through the
server's student, as a prior) against the baseline, and PickupLoc with the oracle's hints as
an observation only and as a prior against the baseline. Success is the training episodes'
rolling success, so with the hints shown. The mean over seeds is drawn with the 95%
bootstrap band that ``docs/results.md`` uses (the same reporting code).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rl_trainer.reporting.report import load_groups
from rl_trainer.reporting.results_page import bootstrap_band
from rl_trainer.running.runlog import WINDOW, read_episodes, rolling_success

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "hints-vs-none.png"


@dataclass(frozen=True)
class Curve:
    results: str
    """The folder under results/ that holds the runs."""
    method: str
    """The runs' method, as their summary.json names it."""
    label: str


@dataclass(frozen=True)
class Panel:
    env: str
    title: str
    curves: tuple[Curve, ...]


PANELS = (
    Panel(
        "BabyAI-GoToObj-v0",
        "GoToObj: the embedded LLM's hints",
        (
            Curve("minigrid", "baseline", "no hints"),
            Curve("student_llm", "llm f=5 prior student", "LLM hints (tuned, via the student)"),
        ),
    ),
    Panel(
        "BabyAI-PickupLoc-v0",
        "PickupLoc: the oracle's hints",
        (
            Curve("minigrid", "baseline", "no hints"),
            Curve("minigrid", "oracle f=1", "oracle hints, observation only"),
            Curve("hint_use_grid", "oracle f=1 prior d=0.1", "oracle hints as a prior"),
        ),
    ),
)


def runs_of(curve: Curve, env: str) -> tuple[Path, ...]:
    for group in load_groups(ROOT / "results" / curve.results):
        if group.env == env and group.method == curve.method:
            return group.runs
    raise SystemExit(f"no runs of {curve.method!r} on {env} under results/{curve.results}")


def seed_curves(runs: tuple[Path, ...], grid: np.ndarray) -> np.ndarray:
    rows = []
    for run in runs:
        frames, rolling = rolling_success(read_episodes(run / "episodes.csv"))
        rows.append(np.interp(grid, frames, rolling, left=np.nan, right=np.nan))
    return np.array(rows)


def draw(out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(PANELS), figsize=(10, 3.6), sharey=True)
    for ax, panel in zip(axes, PANELS, strict=True):
        runs = {curve: runs_of(curve, panel.env) for curve in panel.curves}
        # Up to the shortest budget, so that every curve covers the whole axis.
        last = min(read_episodes(r / "episodes.csv")[-1].frames for rs in runs.values() for r in rs)
        grid = np.linspace(0, last, 200)
        for curve, its_runs in runs.items():
            curves = seed_curves(its_runs, grid)
            seen = ~np.any(np.isnan(curves), axis=0)  # where every seed has a full window
            line = ax.plot(grid[seen], curves[:, seen].mean(axis=0), label=curve.label)[0]
            low, high = bootstrap_band(curves[:, seen])
            ax.fill_between(grid[seen], low, high, alpha=0.15, color=line.get_color())
        ax.set_title(panel.title, fontsize=10)
        ax.set_xlabel("frames")
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    axes[0].set_ylabel(f"success (last {WINDOW} episodes)")
    fig.suptitle(
        "PPO, 3 seeds each (mean, 95% bootstrap band), hints shown; "
        "measured on a 2-core CPU (results/)",
        fontsize=8,
    )
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=OUT)
    print(draw(parser.parse_args().out))


if __name__ == "__main__":
    main()
