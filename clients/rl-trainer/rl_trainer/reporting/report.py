"""``rl-trainer report RUNS_DIR``: tables like the thesis's 5.4 and 5.5, and plots.

Every ``summary.json`` under the folder is one run; runs are grouped by env, algorithm and
method, and seeds are summarised as mean ± the sample standard deviation (``seed_sd``, ddof
1: numpy's default, ddof 0, understates a three-seed spread by about 18%). Learning curves
show the rolling success (mean over seeds, with a band of one such deviation) against frames;
the bars show the frames each method needed to reach each success threshold. Runs against an
opponent (two-player games) group by it too, and get win, draw and loss rates. Runs of a
domain whose return grades an episode beyond success (DoND: a deal's worth, 0 to 10) get the
rolling return too, as a table beside the success (there: the deal rate) and as curves.
Methods whose runs are the same experiment (every seed's ``episodes.csv`` byte-identical) say
so in their row ("= oracle f=5"), so that one experiment is not read as two results.
Runs whose hint server had its student on (issue 28) get a table of their own: how often
the student agreed with the model, and its share of the hints asked
(``rl_trainer.reporting.student``).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rl_trainer.core.ledger import ledger_table
from rl_trainer.domains import domain_names, get_domain
from rl_trainer.reporting import student
from rl_trainer.reporting.groups import Group, load_groups, mean_sd, seed_sd
from rl_trainer.running.runlog import (
    THRESHOLDS,
    WINDOW,
    Episode,
    frames_to_success,
    log_bytes,
    read_episodes,
    rolling_return,
    rolling_success,
    with_first_window,
)

Rolling = Callable[[Sequence[Episode]], tuple[np.ndarray, np.ndarray]]
__all__ = ["Group", "load_groups", "report", "seed_sd"]


def hint_use(summary: dict[str, Any]) -> str:
    """How the run's agent took its hints (``--hint-use``); runs from before the modes
    took them as observations, and a baseline has none."""
    if summary.get("hint_available") is None:
        return "–"
    return str(summary.get("hint_use", "observation"))


def withheld_success(summary: dict[str, Any]) -> float | None:
    """The greedy success with the hints withheld at the run's end, where it was measured."""
    withheld = summary.get("withheld") or {}
    value = withheld.get("final_success")
    return None if value is None else float(value)


def _fingerprint(group: Group) -> tuple[tuple[str, str], ...]:
    """Each run's folder name (the seed) and its episodes' digest."""
    return tuple(
        (run.name, hashlib.sha256(log_bytes(run / "episodes.csv")).hexdigest())
        for run in sorted(group.runs, key=lambda r: r.name)
    )


def same_experiments(groups: Sequence[Group]) -> dict[tuple[str, str, str], list[str]]:
    """For each method whose runs are byte-identical to another method's of the same env and
    algorithm, seed by seed, the other methods' labels."""
    by_print: dict[tuple[Any, ...], list[Group]] = {}
    for g in groups:
        by_print.setdefault((g.env, g.algo, _fingerprint(g)), []).append(g)
    out: dict[tuple[str, str, str], list[str]] = {}
    for same in (gs for gs in by_print.values() if len(gs) > 1):
        for g in same:
            out[(g.env, g.algo, g.method)] = [o.method for o in same if o is not g]
    return out


def _method_cell(g: Group, same: dict[tuple[str, str, str], list[str]]) -> str:
    others = same.get((g.env, g.algo, g.method))
    return f"{g.method} (= {', '.join(others)})" if others else g.method


SAME_NOTE = (
    "A method followed by (= another) is the same experiment as that one: every seed's "
    "`episodes.csv` is byte-identical, so the rows are one result, not several."
)


def success_table(groups: Sequence[Group]) -> str:
    lines = [
        "| env | algo | method | hint use | seeds | final success % | hint available % "
        "| followed % | withheld success % |",
        "|---|---|---|---|---:|---:|---:|---:|---:|",
    ]
    for g in groups:
        s = g.summaries
        lines.append(
            f"| {g.env} | {g.algo} | {g.method} | {hint_use(s[0])} | {len(s)} "
            f"| {mean_sd([x['final_success'] for x in s], 100)} "
            f"| {mean_sd([x['hint_available'] for x in s], 100)} "
            f"| {mean_sd([x['hint_followed'] for x in s], 100)} "
            f"| {mean_sd([withheld_success(x) for x in s], 100)} |"
        )
    return "\n".join(lines)


def frames_table(groups: Sequence[Group]) -> str:
    heads = " | ".join(f"frames to {round(t * 100)}%" for t in THRESHOLDS)
    lines = [f"| env | algo | method | {heads} |", "|---|---|---|" + "---:|" * len(THRESHOLDS)]
    for g in groups:
        cells = []
        for t in THRESHOLDS:
            key = f"{round(t * 100)}"
            values, early = frames_to_success(g.summaries, key)
            cells.append(with_first_window(mean_sd(values, 1, 0) if values else "", early))
        lines.append(f"| {g.env} | {g.algo} | {g.method} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def student_table(groups: Sequence[Group]) -> str:
    """The server's student, for the methods whose runs had one: its agreement with the
    model (over all its labels, and its last 500) and its share of the hints asked, mean ±
    sd over seeds; "" when no run had a student."""
    lines = [
        "| env | algo | method | seeds | student = teacher % | last 500 labels % "
        "| student answers % |",
        "|---|---|---|---:|---:|---:|---:|",
    ]
    for g in groups:
        runs = [s for s in g.summaries if student.has_student(s)]
        if not runs:
            continue
        lines.append(
            f"| {g.env} | {g.algo} | {g.method} | {len(runs)} "
            f"| {mean_sd([student.agreement(s) for s in runs], 100)} "
            f"| {mean_sd([student.agreement(s, recent=True) for s in runs], 100)} "
            f"| {mean_sd([student.answer_share(s) for s in runs], 100)} |"
        )
    return "\n".join(lines) if len(lines) > 2 else ""


OUTCOME_GAMES = 1_000
"""Win/draw/loss rates are over each run's last games (returns +1/0/−1)."""


def outcome_table(groups: Sequence[Group]) -> str:
    """Win, draw and loss rates over seeds, for the runs against an opponent."""
    lines = [
        "| env | algo | method | seeds | win % | draw % | loss % | mean return |",
        "|---|---|---|---:|---:|---:|---:|---:|",
    ]
    same = same_experiments(groups)
    for g in groups:
        if "opponent" not in g.summaries[0]:
            continue
        rates = []
        for run in g.runs:
            returns = np.array(
                [e.episode_return for e in read_episodes(run / "episodes.csv")[-OUTCOME_GAMES:]]
            )
            if len(returns):
                rates.append([np.mean(returns > 0), np.mean(returns == 0), np.mean(returns < 0)])
        wins, draws, losses = (list(r) for r in zip(*rates, strict=True)) if rates else ([], [], [])
        mean_return = [w - lo for w, lo in zip(wins, losses, strict=True)]
        lines.append(
            f"| {g.env} | {g.algo} | {_method_cell(g, same)} | {len(g.runs)} "
            f"| {mean_sd(wins, 100)} "
            f"| {mean_sd(draws, 100)} | {mean_sd(losses, 100)} "
            f"| {mean_sd(mean_return, 1, 2)} |"
        )
    return "\n".join(lines) if len(lines) > 2 else ""


def graded(group: Group) -> bool:
    """The group's domain grades its return beyond success (``TrainerDomain.graded_return``):
    the report adds its rolling return."""
    name = group.summaries[0].get("domain")
    return name in domain_names() and get_domain(name).graded_return


def final_returns(group: Group) -> list[float | None]:
    """Each seed's final rolling return (None for a run without episodes)."""
    finals = []
    for run in group.runs:
        _, rolling = rolling_return(read_episodes(run / "episodes.csv"))
        finals.append(float(rolling[-1]) if len(rolling) else None)
    return finals


def reference_table(groups: Sequence[Group]) -> str:
    """The domain's fixed policies on each env of ``groups`` (``TrainerDomain.references``):
    what a learnt return is read against; "" when the domain has none."""
    lines = [
        "| env | fixed policy | return | success % |",
        "|---|---|---:|---:|",
    ]
    for env in sorted({g.env for g in groups if graded(g)}):
        name = next(g.summaries[0].get("domain") for g in groups if g.env == env)
        if name not in domain_names():
            continue
        for policy, mean, success in get_domain(name).reference_scores(env):
            lines.append(f"| {env} | {policy} | {mean:.2f} | {100 * success:.1f} |")
    return "\n".join(lines) if len(lines) > 2 else ""


def beats_baseline(groups: Sequence[Group], baseline: str = "baseline") -> list[str]:
    """Per env and algorithm, whether the hinted method with the best mean final return
    beats the baseline's by more than the larger of the two seeds' spreads (sample sd)."""
    out = []
    for env, algo in sorted({(g.env, g.algo) for g in groups if graded(g)}):
        mine = [g for g in groups if (g.env, g.algo) == (env, algo) and graded(g)]
        base = next((g for g in mine if g.method == baseline), None)
        others = [g for g in mine if g.method != baseline]
        if base is None or not others:
            continue
        known = {g.method: [f for f in final_returns(g) if f is not None] for g in mine}
        best = max(others, key=lambda g: float(np.mean(known[g.method] or [-np.inf])))
        b, m = known[baseline], known[best.method]
        if len(b) < 2 or len(m) < 2:
            out.append(f"{env} ({algo}): fewer than two seeds, so no spread to judge against.")
            continue
        gap = float(np.mean(m) - np.mean(b))
        spread = max(float(seed_sd(b)), float(seed_sd(m)))
        verdict = "beyond" if gap > spread else "inside"
        out.append(
            f"{env} ({algo}): the best hinted method, {best.method}, ends at {np.mean(m):.2f} "
            f"against the baseline's {np.mean(b):.2f} ({gap:+.2f}), {verdict} the seeds' "
            f"spread ({spread:.2f}, the larger sample sd)."
        )
    return out


def return_table(groups: Sequence[Group]) -> str:
    """The final rolling return and success (DoND: the deal rate) over seeds."""
    lines = [
        f"| env | algo | method | seeds | final return (last {WINDOW}) | final success % |",
        "|---|---|---|---:|---:|---:|",
    ]
    same = same_experiments(groups)
    for g in (g for g in groups if graded(g)):
        lines.append(
            f"| {g.env} | {g.algo} | {_method_cell(g, same)} | {len(g.runs)} "
            f"| {mean_sd(final_returns(g), 1, 2)} "
            f"| {mean_sd([x['final_success'] for x in g.summaries], 100)} |"
        )
    return "\n".join(lines) if len(lines) > 2 else ""


def _curves(
    runs: Sequence[Path], grid: np.ndarray, curve: Rolling = rolling_success
) -> np.ndarray | None:
    curves = []
    for run in runs:
        frames, rolling = curve(read_episodes(run / "episodes.csv"))
        if len(frames):
            curves.append(np.interp(grid, frames, rolling, left=np.nan, right=rolling[-1]))
    return np.array(curves) if curves else None


def plot_learning_curves(
    groups: Sequence[Group],
    path: Path,
    title: str,
    *,
    curve: Rolling = rolling_success,
    ylabel: str = f"rolling success (last {WINDOW} episodes)",
    bounded: bool = True,
) -> Path:
    """Each group's mean curve over seeds with a one-std band; ``bounded``: a rate in [0, 1]."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frames = max(int(s["frames"]) for g in groups for s in g.summaries)
    grid = np.linspace(0, frames, 200)
    fig, ax = plt.subplots(figsize=(7, 4))
    for g in groups:
        curves = _curves(g.runs, grid, curve)
        if curves is None:
            continue
        seen = ~np.all(np.isnan(curves), axis=0)  # before a run's first window: no value
        mean = np.nanmean(curves[:, seen], axis=0)
        std = seed_sd(curves[:, seen], axis=0)
        ax.plot(grid[seen], mean, label=f"{g.method} ({g.algo})")
        ax.fill_between(grid[seen], mean - std, mean + std, alpha=0.2)
    ax.set_xlabel("frames")
    ax.set_ylabel(ylabel)
    if bounded:
        ax.set_ylim(0, 1)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "fewer episodes than one window", ha="center", transform=ax.transAxes)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_return_curves(groups: Sequence[Group], path: Path, title: str) -> Path:
    """The rolling return's curves, for a domain whose return grades an episode (DoND)."""
    ylabel = f"rolling return (last {WINDOW} episodes)"
    return plot_learning_curves(
        groups, path, title, curve=rolling_return, ylabel=ylabel, bounded=False
    )


def plot_frames_to_threshold(groups: Sequence[Group], path: Path, title: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    width = 0.8 / max(len(groups), 1)
    x = np.arange(len(THRESHOLDS))
    for i, g in enumerate(groups):
        means: list[float] = []
        for t in THRESHOLDS:
            values, early = frames_to_success(g.summaries, f"{round(t * 100)}")
            known = [v for v in values if v is not None]
            # a bar only where every seed has a figure: none reached by its first window
            means.append(
                float(np.mean(known)) if len(known) == len(values) and not early else np.nan
            )
        ax.bar(x + i * width, means, width, label=f"{g.method} ({g.algo})")
    ax.set_xticks(x + width * (len(groups) - 1) / 2, [f"{round(t * 100)}%" for t in THRESHOLDS])
    ax.set_ylabel("frames to reach (all seeds; missing: not reached)")
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_run(run_dir: Path) -> Path:
    summary = json.loads((run_dir / "summary.json").read_text())
    group = Group(summary["env"], summary["algo"], summary["method"], (run_dir,), (summary,))
    title = f"{summary['env']}, seed {summary['seed']}"
    return plot_learning_curves([group], run_dir / "learning_curve.png", title)


def report(runs_dir: Path) -> str:
    """Writes report.md and the plots into ``runs_dir``; returns the markdown."""
    groups = load_groups(runs_dir)
    if not groups:
        raise FileNotFoundError(f"no summary.json under {runs_dir}")
    from rl_trainer.reporting.evaluation_report import EVALUATION_NOTE, evaluation_table

    parts = [f"# Report: {runs_dir}", ""]
    matched = evaluation_table(groups)
    if matched:  # what each agent learnt of the task itself, at the same frames
        parts += ["## At matched frames: hinted, hints withheld, baseline", "", matched, ""]
        parts += [EVALUATION_NOTE, ""]
    parts += ["## Final success in training (rolling, last 100 episodes)", ""]
    parts += [
        success_table(groups),
        "",
        "## Frames to success thresholds",
        "",
        frames_table(groups),
    ]
    costs = ledger_table([(g.env, g.algo, g.method, g.summaries) for g in groups])
    if costs:  # calls, who answered, tokens, model time and cost (rl_trainer.core.ledger)
        parts += ["", "## Cost ledger (mean per run)", "", costs]
    students = student_table(groups)
    if students:  # the server's figures, over its life (rl_trainer.reporting.student)
        parts += ["", "## The hint server's student", "", students]
    outcomes = outcome_table(groups)
    if outcomes:
        parts += ["", f"## Win, draw and loss (last {OUTCOME_GAMES:,} games of each run)", ""]
        parts.append(outcomes)
    returns = return_table(groups)
    if returns:
        parts += ["", f"## Final return (rolling, last {WINDOW} episodes)", "", returns]
    for env in sorted({g.env for g in groups}):
        env_groups = [g for g in groups if g.env == env]
        curve = plot_learning_curves(env_groups, runs_dir / f"{env}_curves.png", env)
        bars = plot_frames_to_threshold(env_groups, runs_dir / f"{env}_frames.png", env)
        parts += [
            "",
            f"## {env}",
            "",
            f"![learning curves]({curve.name})",
            f"![frames]({bars.name})",
        ]
        if any(graded(g) for g in env_groups):
            path = plot_return_curves(env_groups, runs_dir / f"{env}_return.png", env)
            parts.append(f"![return]({path.name})")
    text = "\n".join(parts) + "\n"
    (runs_dir / "report.md").write_text(text)
    return text
