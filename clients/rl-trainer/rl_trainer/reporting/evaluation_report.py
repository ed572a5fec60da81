"""The evaluation at matched frames as a table: hinted, hints withheld and the baseline side
by side, from each run's ``summary.json`` ``evaluation`` (``rl_trainer.algos.evaluation``).

Every figure is the policy's on the same held-out levels at the same frames, so rows compare
as they stand: a hinted agent's withheld success against the baseline's is what it learnt of
the task itself, and its hinted success what it does with its teacher beside it. Random
hints, given the same way, are the control for the hint's mere presence in the observation:
each env's random rows are marked so.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rl_trainer.reporting.groups import Group, mean_sd, seed_sd

HEADLINE = ("withheld", "sampling")


def evaluated(groups: Sequence[Group]) -> list[Group]:
    """The groups whose every run has an evaluation."""
    return [g for g in groups if all("evaluation" in s for s in g.summaries)]


def final(summary: dict[str, Any], view: str, mode: str) -> float | None:
    """The figure at the run's last evaluation point, where taken."""
    curve = (summary["evaluation"].get(view) or {}).get(mode) or []
    value = curve[-1] if curve else None
    return None if value is None else float(value)


def frames_to(summary: dict[str, Any], view: str, threshold: str) -> float | None:
    value = ((summary["evaluation"].get(view) or {}).get("frames_to") or {}).get(threshold)
    return None if value is None else float(value)


def _source(summary: dict[str, Any]) -> str:
    return str((summary.get("config") or {}).get("hints", "none"))


def _is_baseline(group: Group) -> bool:
    return _source(group.summaries[0]) == "none"


def budget(group: Group) -> int:
    """The frames of the group's last evaluation point: rows compare within an env and a
    budget, so that a 500,000-frame run is never set beside a 100,000-frame baseline."""
    return int(group.summaries[0]["evaluation"]["frames"][-1])


def gap_to_baseline(group: Group, baseline: Group | None) -> str:
    """The headline's mean difference to the baseline's on the same seeds, in points, and
    whether it is more than the two spreads together (a rough test for three seeds, said as
    such)."""
    if baseline is None or group is baseline:
        return "–"
    # On the seeds both ran, where the runs say theirs: a seed more of the baseline alone
    # would move the gap by its luck.
    seeds = {s.get("seed") for s in group.summaries} - {None}
    paired = [s for s in baseline.summaries if s.get("seed") in seeds]
    mine = [final(s, *HEADLINE) for s in group.summaries]
    base = [final(s, *HEADLINE) for s in paired or baseline.summaries]
    a = [v for v in mine if v is not None]
    b = [v for v in base if v is not None]
    if not a or not b:
        return "–"
    frames_a = {tuple(s["evaluation"]["frames"])[-1:] for s in group.summaries}
    frames_b = {tuple(s["evaluation"]["frames"])[-1:] for s in baseline.summaries}
    if frames_a != frames_b:
        return "frames differ"
    gap = 100 * (np.mean(a) - np.mean(b))
    spread = 100 * (float(seed_sd(a)) + float(seed_sd(b)))
    beyond = "" if len(a) < 2 or len(b) < 2 else (" *" if abs(gap) > spread else "")
    return f"{gap:+.1f}{beyond}"


def _frames_cell(summaries: Sequence[dict[str, Any]], view: str, threshold: str) -> str:
    """Frames to a threshold over seeds; a None is a seed that never reached it. A seed
    past it at the first point has no figure (its frame is the first point's, a floor) and
    is counted apart, never as 'never'."""
    floors = [
        threshold in ((s["evaluation"].get(view) or {}).get("reached_by_first_point") or ())
        for s in summaries
    ]
    values = [
        frames_to(s, view, threshold)
        for s, floor in zip(summaries, floors, strict=True)
        if not floor
    ]
    text = (
        "" if not values else "never" if all(v is None for v in values) else mean_sd(values, 1, 0)
    )
    early = sum(floors)
    note = f"{early} by the first point" if early else ""
    return f"{text} ({note})" if text and note else text or note


def evaluation_table(groups: Sequence[Group]) -> str:
    """One row per env, budget and method: at the last evaluation point, the success with the
    hints withheld (sampling, the headline; greedy), with them shown, the frames to 50%
    withheld, and the headline's gap to the env's baseline; "" when no run was evaluated."""
    rows = evaluated(groups)
    if not rows:
        return ""
    baselines = {(g.env, budget(g)): g for g in rows if _is_baseline(g)}
    lines = [
        "| env | method | seeds | frames | withheld, sampling % | withheld, greedy % "
        "| hinted, sampling % | frames to 50% withheld | vs baseline, points |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for g in sorted(rows, key=lambda g: (g.env, budget(g), not _is_baseline(g), g.method)):
        s = g.summaries
        frames = budget(g)
        control = " (control)" if _source(s[0]) == "random" else ""
        hinted = [final(x, "hinted", "sampling") for x in s]
        lines.append(
            f"| {g.env} | {g.method}{control} | {len(s)} | {frames:,} "
            f"| {mean_sd([final(x, *HEADLINE) for x in s], 100)} "
            f"| {mean_sd([final(x, 'withheld', 'greedy') for x in s], 100)} "
            f"| {mean_sd(hinted, 100) if any(v is not None for v in hinted) else '–'} "
            f"| {_frames_cell(s, 'withheld', '50')} "
            f"| {gap_to_baseline(g, baselines.get((g.env, frames)))} |"
        )
    return "\n".join(lines)


EVALUATION_NOTE = (
    "Each run's policy at its last evaluation point, on the same held-out levels for every "
    "run (rl_trainer.algos.evaluation): with the hints withheld (the neutral hint and "
    "`hint_available = 0` at every step), sampling its actions as in training (the "
    "headline) and greedily; and with the hints shown, for the cheap sources. Mean ± the "
    "seeds' sample sd. Frames to 50% are interpolated between evaluation points ('never' "
    "counts seeds that did not get there; a seed past 50% at the first point is counted "
    "apart, its frame a floor). The gap to the baseline is on the seeds both ran; \\* marks "
    "one larger than the two spreads together. Random hints are the control for a hint's "
    "mere presence."
)


def _points(summary: dict[str, Any], view: str) -> list[float]:
    values = (summary["evaluation"].get(view) or {}).get("sampling", [])
    return [np.nan if v is None else float(v) for v in values]


def plot_matched_curves(env: str, groups: Sequence[Group], path: Path) -> Path:
    """Each method's success with the hints withheld (sampling) against frames, mean over
    seeds with a band of one sd, at the evaluation points; dashed: with the hints shown."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import to_hex

    fig, ax = plt.subplots(figsize=(7, 4))
    for g in sorted(groups, key=lambda g: (not _is_baseline(g), g.method)):
        frames = np.array(g.summaries[0]["evaluation"]["frames"], dtype=float)
        color: str | None = None
        for view, style in (("withheld", "-"), ("hinted", "--")):
            curves = [_points(s, view) for s in g.summaries]
            if not curves[0] or any(len(c) != len(frames) for c in curves):
                continue
            data = np.array(curves, dtype=float)
            keep = ~np.isnan(data).any(axis=0)
            mean, sd = data[:, keep].mean(axis=0), seed_sd(data[:, keep], axis=0)
            label = g.method if view == "withheld" else f"{g.method}, hints shown"
            line = ax.plot(frames[keep], mean, style, label=label, color=color)[0]
            # The same method's views in one colour; a line's colour may come back as RGB.
            color = to_hex(line.get_color())
            if view == "withheld":
                ax.fill_between(frames[keep], mean - sd, mean + sd, alpha=0.15, color=color)
    ax.set_xlabel("frames")
    ax.set_ylabel("success on held-out levels (sampling)")
    ax.set_ylim(0, 1)
    ax.set_title(f"{env}: hints withheld (solid) and shown (dashed)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def matched_section(runs_dirs: Sequence[Path], figures: Path) -> list[str]:
    """The results page's section for folders of runs evaluated at matched frames: one
    table (each env and budget beside its own baseline), its note and a curve per env and
    budget."""
    from rl_trainer.reporting.groups import load_groups

    groups = [g for runs_dir in runs_dirs for g in evaluated(load_groups(runs_dir))]
    if not groups:
        return []
    sources = ", ".join(f"`{runs_dir}/`" for runs_dir in runs_dirs)
    parts = [
        "## Hints that teach: at matched frames, hints withheld",
        "",
        f"From {sources}. {EVALUATION_NOTE}",
        "",
        evaluation_table(groups),
    ]
    for env, frames in sorted({(g.env, budget(g)) for g in groups}):
        path = plot_matched_curves(
            env,
            [g for g in groups if (g.env, budget(g)) == (env, frames)],
            figures / f"{env}_{frames}_matched.png",
        )
        parts += [
            "",
            f"![{env}, {frames:,} frames: hints withheld and shown]({figures.name}/{path.name})",
        ]
    return [*parts, ""]
