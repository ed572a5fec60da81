"""The results page (``rl-trainer report RUNS --markdown docs/results.md``): the thesis's
Tables 5.4-5.6 quantities from a folder of finished runs, with the thesis's own figures
beside ours, banded learning curves, the robustness plot and the runs still pending.

Every figure is over seeds: the mean and a 95% percentile-bootstrap interval (resampling the
seeds, ``BOOTSTRAP`` times). With three seeds such an interval is coarse: it shows the spread
of the seeds, no more. Final success is given over our window (100 episodes) and over the
thesis's (1,000; from the same ``episodes.csv``), so that both compare.
"""

from __future__ import annotations

import json
import platform
import subprocess
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rl_trainer.domains import TrainerDomain, all_domains, domain_names, get_domain
from rl_trainer.reporting.report import (
    OUTCOME_GAMES,
    SAME_NOTE,
    Group,
    beats_baseline,
    graded,
    hint_use,
    load_groups,
    outcome_table,
    plot_learning_curves,
    plot_return_curves,
    reference_table,
    return_table,
    same_experiments,
    student_table,
    success_table,
)
from rl_trainer.reporting.thesis import ThesisComparison, ThesisEnv
from rl_trainer.running.runlog import (
    THRESHOLDS,
    WINDOW,
    frames_to_success,
    read_episodes,
    rolling_success,
    summarize,
    with_first_window,
)

BOOTSTRAP = 10_000
THESIS_WINDOW = 1_000
ROBUSTNESS_TARGET = 10.0
"""Points of final success that even q = 1.0 may cost against the baseline (issue 15)."""


def thesis_domain() -> tuple[TrainerDomain, ThesisComparison]:
    """The domain whose runs the page's main part compares with the thesis
    (``TrainerDomain.thesis``), and its comparison."""
    found = [d for d in all_domains() if d.thesis is not None]
    if len(found) != 1:
        raise ValueError(f"{len(found)} domains have thesis figures; the page compares one")
    comparison = found[0].comparison()
    assert comparison is not None
    return found[0], comparison


def thesis_env(env: str) -> ThesisEnv | None:
    return thesis_domain()[1].envs.get(env)


def bootstrap_mean(values: Sequence[float], seed: int = 0) -> tuple[float, float, float]:
    """(mean, 2.5th, 97.5th percentile of the resampled means). numpy alone: a percentile
    bootstrap of a mean is a resample and two quantiles, not worth a dependency."""
    data = np.asarray(values, dtype=np.float64)
    rng = np.random.default_rng(seed)
    means = data[rng.integers(0, len(data), (BOOTSTRAP, len(data)))].mean(axis=1)
    low, high = np.percentile(means, [2.5, 97.5])
    return float(data.mean()), float(low), float(high)


def bootstrap_band(curves: np.ndarray, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The 95% band of the mean curve over seeds (rows), column by column."""
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, curves.shape[0], (1_000, curves.shape[0]))
    means = curves[picks].mean(axis=1)
    low, high = np.percentile(means, [2.5, 97.5], axis=0)
    return low, high


def _pct(values: Sequence[float]) -> str:
    mean, low, high = bootstrap_mean([v * 100 for v in values])
    return f"{mean:.1f} [{low:.1f}, {high:.1f}]" if len(values) > 1 else f"{mean:.1f}"


def _frames(value: float) -> str:
    return f"{value / 1e6:.2f}M" if value >= 1e6 else f"{value / 1e3:.0f}K"


def _to_threshold(runs: Sequence[dict[str, Any]], key: str) -> str:
    values, early = frames_to_success(runs, key)
    return with_first_window(_reached(values), early)


def _reached(values: Sequence[int | None]) -> str:
    known = [v for v in values if v is not None]
    if not values:
        return ""
    if not known:
        return "never"
    never = len(values) - len(known)
    if never:
        return f"{_frames(float(np.mean(known)))} ({never}/{len(values)} never)"
    mean, low, high = bootstrap_mean([float(v) for v in known])
    if len(known) == 1:
        return _frames(mean)
    return f"{_frames(mean)} [{_frames(low)}, {_frames(high)}]"


def _mean_pct(values: Sequence[float | None]) -> str:
    """A per-seed share's mean over the seeds that have it, in %."""
    known = [float(v) for v in values if v is not None]
    return f"{100 * np.mean(known):.0f}" if known else "–"


def _followed(group: Group) -> str:
    """The share of hinted steps whose action was the hint's, over seeds (chance: 1/7)."""
    return _mean_pct([s.get("hint_followed") for s in group.summaries])


def _matched(group: Group) -> str:
    """The share of shown hints that were the bot's action, over seeds: what a hint is worth
    (the oracle's are all, the noisy oracle's about 1 − q)."""
    return _mean_pct([(s.get("hint_quality") or {}).get("matched_oracle") for s in group.summaries])


def _budgets(group: Group) -> str:
    """The runs' frames; seeds of different budgets (a sweep half rerun) show each, marked."""
    budgets = sorted({int(s["frames"]) for s in group.summaries})
    text = " / ".join(_frames(float(b)) for b in budgets)
    return text if len(budgets) == 1 else f"{text} (mixed)"


def _thesis_window(group: Group) -> list[dict[str, Any]]:
    """Each run's summary over the thesis's 1,000-episode window."""
    return [summarize(read_episodes(run / "episodes.csv"), THESIS_WINDOW) for run in group.runs]


def env_table(env: str, groups: Sequence[Group]) -> str:
    thesis = thesis_env(env)
    budget = f"thesis, {thesis.budget / 1e6:.0f}M frames" if thesis else "thesis"
    heads = " | ".join(f"frames to {round(t * 100)}%" for t in THRESHOLDS)
    lines = [
        f"| method | frames | seeds | final success % (last {WINDOW}) | (last {THESIS_WINDOW:,})"
        f" | {budget} | {heads} | to 50% / 75% (last {THESIS_WINDOW:,})"
        " | thesis frames to 50% / 75% | hint = bot % | hint followed % | hint use |",
        "|---|---:|---:|---:|---:|---:|" + "---:|" * len(THRESHOLDS) + "---:|---|---:|---:|---|",
    ]
    for g in sorted(groups, key=lambda g: _method_order(g.method)):
        finals = [float(s["final_success"]) for s in g.summaries if s["final_success"] is not None]
        wide_runs = _thesis_window(g)
        wide = [float(w["final_success"]) for w in wide_runs if w["final_success"] is not None]
        wide_frames = " / ".join(_to_threshold(wide_runs, k) for k in ("50", "75"))
        cells = [_to_threshold(g.summaries, f"{round(t * 100)}") for t in THRESHOLDS]
        theirs = thesis.final.get(g.method) if thesis else None
        their_frames = thesis.frames.get(g.method, {}) if thesis else {}
        frames_text = " / ".join(their_frames.get(k, "–") for k in ("50", "75"))
        if "25" in their_frames:
            frames_text = f"25%: {their_frames['25']}"
        lines.append(
            f"| {g.method} | {_budgets(g)} | {len(g.summaries)} "
            f"| {_pct(finals) if finals else '–'} | {_pct(wide) if wide else '–'} "
            f"| {'–' if theirs is None else f'{theirs:.1f}'} | "
            + " | ".join(cells)
            + f" | {wide_frames} | {frames_text if their_frames else '–'} | {_matched(g)} "
            f"| {_followed(g)} | {hint_use(g.summaries[0])} |"
        )
    return "\n".join(lines)


_ORDER = ("baseline", "baseline +text", "oracle f=1", "oracle f=5", "noisy", "random", "llm")


def _method_order(method: str) -> tuple[int, str]:
    for i, prefix in enumerate(_ORDER):
        if method == prefix or (prefix in ("noisy", "llm") and method.startswith(prefix)):
            return i, method
    return len(_ORDER), method


def _curves(runs: Sequence[Path], grid: np.ndarray) -> np.ndarray | None:
    curves = []
    for run in runs:
        frames, rolling = rolling_success(read_episodes(run / "episodes.csv"))
        if len(frames):
            curves.append(np.interp(grid, frames, rolling, left=np.nan, right=rolling[-1]))
    return np.array(curves) if curves else None


def plot_banded_curves(env: str, groups: Sequence[Group], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frames = max(int(s["frames"]) for g in groups for s in g.summaries)
    grid = np.linspace(0, frames, 200)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for g in sorted(groups, key=lambda g: _method_order(g.method)):
        curves = _curves(g.runs, grid)
        if curves is None:
            continue
        seen = ~np.any(np.isnan(curves), axis=0)  # where every seed has a window
        if not seen.any():
            continue
        mean = curves[:, seen].mean(axis=0)
        line = ax.plot(grid[seen], mean, label=f"{g.method} (n={len(g.runs)})")[0]
        if len(g.runs) > 1:
            low, high = bootstrap_band(curves[:, seen])
            ax.fill_between(grid[seen], low, high, alpha=0.15, color=line.get_color())
    thesis = thesis_env(env)
    if thesis is not None:  # its final figures, at its own budget, beside our curves
        methods = {g.method for g in groups}
        lines = [f"{m}: {v:.1f}%" for m, v in thesis.final.items() if m in methods]
        if lines:
            head = f"thesis, {thesis.budget / 1e6:.0f}M frames, seed 42, final:"
            ax.text(
                0.99,
                0.35,
                "\n".join([head, *lines]),
                transform=ax.transAxes,
                ha="right",
                va="bottom",
                fontsize=7,
                bbox={"boxstyle": "round", "facecolor": "white", "alpha": 0.8},
            )
    ax.set_xlabel("frames")
    ax.set_ylabel(f"rolling success (last {WINDOW} episodes)")
    ax.set_ylim(0, 1)
    ax.set_title(f"{env}: mean over seeds, 95% bootstrap band")
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def noise_of(group: Group) -> float | None:
    """The hint noise q of a group in the robustness sweep; the oracle f=1 is q = 0. Read
    from the runs' settings, or from the method's label for runs that predate them."""
    config = group.summaries[0].get("config")
    if config is not None:
        if config["hint_every"] != 1 or config.get("hint_use", "observation") != "observation":
            return None
        return {"oracle": 0.0, "noisy": float(config["noise"])}.get(config["hints"])
    if group.method == "oracle f=1":
        return 0.0
    if group.method.startswith("noisy q="):
        return float(group.method.removeprefix("noisy q="))
    return None


def robustness(groups: Sequence[Group]) -> dict[str, dict[str, Any]]:
    """By env: q → final successes, and the baseline's."""
    out: dict[str, dict[str, Any]] = {}
    for env in thesis_domain()[1].robustness_envs:
        by_q: dict[float, list[float]] = {}
        baseline: list[float] = []
        for g in groups:
            if g.env != env:
                continue
            finals = [
                float(s["final_success"]) for s in g.summaries if s["final_success"] is not None
            ]
            q = noise_of(g)
            if q is not None:
                by_q[q] = finals
            elif g.method == "baseline":
                baseline = finals
        out[env] = {"q": dict(sorted(by_q.items())), "baseline": baseline}
    return out


def plot_robustness(data: dict[str, dict[str, Any]], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for env, d in data.items():
        qs = [q for q, v in d["q"].items() if v]
        if not qs:
            continue
        stats = [bootstrap_mean([x * 100 for x in d["q"][q]]) for q in qs]
        means = np.array([s[0] for s in stats])
        errors = np.array([[s[0] - s[1] for s in stats], [s[2] - s[0] for s in stats]])
        line = ax.errorbar(qs, means, yerr=errors, marker="o", capsize=3, label=env)
        if d["baseline"]:
            ax.axhline(
                100 * float(np.mean(d["baseline"])),
                ls="--",
                color=line[0].get_color(),
                alpha=0.6,
                label=f"{env} baseline",
            )
    ax.set_xlabel("hint noise q (share of hints that are not the bot's action)")
    ax.set_ylabel(f"final success % (last {WINDOW})")
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.set_title("Robustness to misleading hints (f=1)")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def robustness_text(data: dict[str, dict[str, Any]]) -> str:
    lines = []
    for env, d in data.items():
        worst = d["q"].get(1.0)
        if not worst or not d["baseline"]:
            lines.append(f"- {env}: q = 1.0 or the baseline not finished yet: pending.")
            continue
        cost = 100 * (float(np.mean(d["baseline"])) - float(np.mean(worst)))
        verdict = "met" if cost < ROBUSTNESS_TARGET else "NOT met"
        lines.append(
            f"- {env}: q = 1.0 costs {cost:.1f} points of final success against the baseline "
            f"({len(worst)} and {len(d['baseline'])} seeds); target < {ROBUSTNESS_TARGET:.0f}: "
            f"{verdict}."
        )
    return "\n".join(lines)


def pending_text(configs: Sequence[Path]) -> str:
    from rl_trainer.running.settings import env_label, method_label
    from rl_trainer.running.sweep import load_runs, pending

    lines = []
    for config in configs:
        runs, _ = load_runs(config)
        todo = pending(runs)
        lines.append(f"- `{config}`: {len(runs) - len(todo)} of {len(runs)} runs finished.")
        missing: dict[tuple[str, str], list[int]] = {}
        for args, seed in todo:
            missing.setdefault((env_label(args), method_label(args)), []).append(seed)
        for (env, method), seeds in missing.items():
            lines.append(f"  - pending: {env} {method}, seeds {seeds}")
    return "\n".join(lines)


def _provenance(runs_dir: Path) -> str:
    path = runs_dir / "provenance.json"
    if not path.exists():
        return "No provenance.json beside the runs."
    p = json.loads(path.read_text())
    commands = ", ".join(f"`{c}`" for c in p.get("commands", []))
    return (
        f"Machine: {p.get('machine')}. Commit: `{p.get('commit')}` ({p.get('note', '')}). "
        f"Commands: {commands}. Started {p.get('started')}."
    )


def thesis_budget_section(runs_dir: Path, figures: Path) -> list[str]:
    """The thesis's settings at the thesis's budget: the same table as Tables 5.4-5.6's,
    with banded curves, from the finished runs of ``runs_dir``; runs still under way are
    named with the frames they reached."""
    domain, _ = thesis_domain()
    groups = [g for g in load_groups(runs_dir) if domain.owns_env(g.env)]
    parts = [
        "",
        "## The thesis's settings at the thesis's budget",
        "",
        "Its own settings (configs/thesis_budget.yaml: the full grid, the hint as a learned "
        "embedding, torch-ac's PPO hyperparameters) at its own budget, beside its figures. "
        + _provenance(runs_dir),
    ]
    for env in sorted({g.env for g in groups}):
        env_groups = [g for g in groups if g.env == env]
        name = f"{env}_thesis_budget_curves.png"
        curves = plot_banded_curves(env, env_groups, figures / name)
        parts += ["", f"### {env}", "", env_table(env, env_groups), ""]
        parts += [f"![{env} at the thesis's budget]({figures.name}/{curves.name})"]
    running = under_way(runs_dir)
    if running:
        parts += [
            "",
            "Under way (`rl-trainer sweep` on their config resumes them from their last "
            "checkpoint on the machine that holds it):",
            "",
        ]
        parts += [f"- `{run}`: {frames:,} frames so far" for run, frames in running]
    if not groups and not running:
        parts += ["", f"No runs in `{runs_dir}` yet."]
    return parts


def student_section(runs_dir: Path, baselines: Sequence[Group], figures: Path) -> list[str]:
    """The embedded LLM's hints served through the server's student (issue 28,
    configs/student_llm.yaml), beside the grid's baseline on the same env, and what the
    student itself did: its agreement with the model before each label trained it, and its
    share of the hints (``rl-trainer report``'s student table)."""
    groups = load_groups(runs_dir)
    parts = [
        "",
        "## The embedded LLM through the student",
        "",
        "The tuned model's hints (models/minigrid-relative) answered at once by the server's "
        "student, a small network trained online on the model's answers, which keeps "
        "labelling in the background (docs/student.md), with the hint as a prior "
        "(docs/hint-use.md); the baseline row is the grid's above, at its own budget. "
        + _provenance(runs_dir),
    ]
    for env in sorted({g.env for g in groups}):
        env_groups = [g for g in groups if g.env == env]
        base = [b for b in baselines if b.env == env and b.method == "baseline"]
        name = f"{env}_student_curves.png"
        curves = plot_banded_curves(env, [*base, *env_groups], figures / name)
        parts += ["", f"### {env}", "", env_table(env, [*base, *env_groups]), ""]
        parts += [f"![{env} through the student]({figures.name}/{curves.name})"]
        parts += ["", student_table(env_groups)]
    if not groups:
        parts += ["", f"No runs in `{runs_dir}` yet."]
    return parts


def under_way(runs_dir: Path) -> list[tuple[Path, int]]:
    """Runs with episodes but no summary yet, and the frames of their last episode."""
    out = []
    for episodes in sorted(runs_dir.rglob("episodes.csv")):
        if (episodes.parent / "summary.json").exists():
            continue
        rows = read_episodes(episodes)
        out.append((episodes.parent, rows[-1].frames if rows else 0))
    return out


def extended_section(runs_dir: Path, figures: Path) -> list[str]:
    """A compact domain's section: its runs' outcome or return table and its curves."""
    groups = load_groups(runs_dir)
    if not groups:
        return []
    domain = str(groups[0].summaries[0].get("domain", runs_dir.name))
    section = get_domain(domain).results_section if domain in domain_names() else None
    title, thesis = section or (domain, "")
    parts = ["", f"## {title}", "", thesis, "", _provenance(runs_dir), ""]
    outcomes = outcome_table(groups)
    returns = return_table(groups)
    if outcomes:
        parts += [f"Win, draw and loss over the last {OUTCOME_GAMES:,} games of each run:"]
        parts += ["", outcomes]
    if returns:
        parts += ["", "Final rolling return and deal rate:", "", returns]
        parts += [""] + [f"- {line}" for line in beats_baseline(groups)]
        references = reference_table(groups)
        if references:
            parts += [
                "",
                "Fixed policies on the same envs, not learnt (the yardsticks above):",
                "",
                references,
            ]
    if not (outcomes or returns):
        parts.append(success_table(groups))
    if same_experiments(groups):
        parts += ["", SAME_NOTE]
    for env in sorted({g.env for g in groups}):
        env_groups = [g for g in groups if g.env == env]
        name = f"{env}_curves.png"
        plot = plot_return_curves if any(graded(g) for g in env_groups) else plot_learning_curves
        plot(env_groups, figures / name, env)
        parts += ["", f"![{env} learning curves]({figures.name}/{name})"]
    return parts


def _head() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True
        )
        return out.stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def results_page(
    runs_dir: Path,
    markdown: Path,
    configs: Sequence[Path] = (),
    intro: Path | None = None,
    extended: Sequence[Path] = (),
    thesis_budget: Path | None = None,
    student: Path | None = None,
    matched: Sequence[Path] = (),
) -> str:
    """Writes ``markdown`` and its figures (in a folder named after it); returns the text.

    ``matched``: folders of runs evaluated at matched frames (hinted, withheld, baseline),
    one section of their own first;
    ``intro``: a hand-written markdown file put first instead of the comparison's
    ``differences``;
    ``extended``: folders of TicTacToe or DoND runs, a section each after Minigrid's;
    ``thesis_budget``: a folder of Minigrid runs at the thesis's settings and budget;
    ``student``: a folder of Minigrid runs whose LLM hints came through the server's student.
    """
    domain, comparison = thesis_domain()
    groups = [g for g in load_groups(runs_dir) if domain.owns_env(g.env)]
    figures = markdown.parent / markdown.stem
    figures.mkdir(parents=True, exist_ok=True)
    rel = figures.name
    command = f"rl-trainer report {runs_dir} --markdown {markdown}"
    if configs:
        command += " --configs " + " ".join(str(c) for c in configs)
    if extended:
        command += " --extended " + " ".join(str(e) for e in extended)
    if thesis_budget is not None:
        command += f" --thesis-budget {thesis_budget}"
    if student is not None:
        command += f" --student {student}"
    if matched:
        command += " --matched " + " ".join(str(m) for m in matched)
    parts = [
        "# Results",
        "",
        f"Generated by `{command}` at commit `{_head()}` on {platform.node() or 'this machine'}"
        f" from the committed `{runs_dir}/`; do not edit by hand.",
        "",
        _provenance(runs_dir),
        "",
    ]
    if matched:
        from rl_trainer.reporting.evaluation_report import matched_section

        parts += matched_section(matched, figures)
    parts += [
        intro.read_text().strip() if intro is not None else comparison.differences.strip(),
        "",
    ]
    parts += [
        "## Final success and frames to thresholds (thesis Tables 5.4-5.6)",
        "",
        "Mean over seeds [95% bootstrap interval]. Frames to a threshold count from the first "
        f'full window ({WINDOW} episodes); "k/n never" means k seeds never reached it within '
        "the run's frames (the mean is then over the others). The thesis column is its single "
        "seed at its own budget.",
    ]
    for env in sorted({g.env for g in groups}):
        env_groups = [g for g in groups if g.env == env]
        curves = plot_banded_curves(env, env_groups, figures / f"{env}_curves.png")
        parts += [
            "",
            f"### {env}",
            "",
            env_table(env, env_groups),
            "",
            f"![{env} learning curves]({rel}/{curves.name})",
        ]
        thesis = thesis_env(env)
        if thesis is not None:
            base = thesis_domain()[1].figures + thesis.figures
            parts += [
                "",
                f"The thesis's own plots for {env} ({thesis.budget / 1e6:.0f}M frames, seed 42): "
                f"[learning curves]({base}/no_text_comparisons.png), "
                f"[with text]({base}/with_text_comparisons.png), "
                f"[frames to thresholds]({base}/frames_to_thresholds_no_text.png).",
            ]
    if thesis_budget is not None:
        parts += thesis_budget_section(thesis_budget, figures)
    if student is not None:
        parts += student_section(student, groups, figures)
    data = robustness(groups)
    plot = plot_robustness(data, figures / "robustness.png")
    parts += [
        "",
        "## Robustness to misleading hints",
        "",
        "Final success against the noise q of the oracle's hints at f=1 (q = 0 is the oracle "
        "f=1 run; q = 1.0: the hint is never the bot's action), the baseline dashed.",
        "",
        f"![robustness]({rel}/{plot.name})",
        "",
        robustness_text(data),
    ]
    for folder in extended:
        parts += extended_section(folder, figures)
    if configs:
        parts += ["", "## Pending", "", pending_text(configs)]
    text = "\n".join(parts) + "\n"
    markdown.write_text(text)
    return text
