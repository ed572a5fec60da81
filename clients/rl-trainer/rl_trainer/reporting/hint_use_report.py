"""The hint-use results page: how the agent takes a hint, against the baseline.

    python -m rl_trainer.reporting.hint_use_report [--runs results/hint_use]
        [--reference results/minigrid] [--llm results/hint_use_llm]

Reads the runs of ``configs/hint_use_screen.yaml`` (``--runs``) and, for the baseline and the
observation mode (the thesis's method), the committed Minigrid grid's runs at the same
settings (``--reference``), on the seeds both have. Writes a table per env (mean ± sample
standard deviation over seeds), the LLM runs (``--llm``) with what their hints were worth,
the issue's targets with a verdict each, and one plot of learning curves per env into
``docs/hint-use.md``'s results section.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from rl_trainer.reporting.report import (
    Group,
    hint_use,
    load_groups,
    plot_learning_curves,
    seed_sd,
    withheld_success,
)

BEGIN, END = "<!-- results:begin -->", "<!-- results:end -->"
SOURCES = ("baseline", "oracle f=1", "oracle f=5", "noisy q=1.0", "random")
"""The reference grid's methods that the screen compares with."""


@dataclass(frozen=True)
class Row:
    env: str
    source: str
    """The hint source and cadence (the reference grid's method label)."""
    mode: str
    group: Group

    @property
    def label(self) -> str:
        return self.source if self.source == "baseline" else f"{self.source}, {self.mode}"

    def values(self, key: str) -> list[Any]:
        return [s.get(key) for s in self.group.summaries]

    @property
    def success(self) -> list[float]:
        return [float(v or 0.0) for v in self.values("final_success")]

    @property
    def frames_to_50(self) -> list[int | None]:
        return [s["frames_to_success"]["50"] for s in self.group.summaries]

    @property
    def withheld(self) -> list[float | None]:
        return [withheld_success(s) for s in self.group.summaries]


def _seed(run: Path) -> int:
    return int(run.name.removeprefix("seed"))


def _only_seeds(group: Group, seeds: set[int]) -> Group | None:
    kept = [(r, s) for r, s in zip(group.runs, group.summaries, strict=True) if _seed(r) in seeds]
    if not kept:
        return None
    return replace(group, runs=tuple(r for r, _ in kept), summaries=tuple(s for _, s in kept))


def load(runs_dir: Path, reference_dir: Path) -> list[Row]:
    screened = load_groups(runs_dir)
    rows: list[Row] = []
    for group in screened:
        mode = hint_use(group.summaries[0])
        source = group.method.removesuffix(" state").removesuffix(f" {mode}")
        label = mode + (" (state gate)" if group.method.endswith(" state") else "")
        rows.append(Row(group.env, source, label, group))
    envs = {row.env for row in rows}
    seeds = {_seed(r) for row in rows for r in row.group.runs}
    own = {(row.env, row.source, row.mode) for row in rows}
    for group in load_groups(reference_dir):
        if group.env not in envs or group.method not in SOURCES:
            continue
        if (group.env, group.method, hint_use(group.summaries[0])) in own:
            continue  # the screen's own runs of it (a baseline with its greedy evaluation)
        if group.method != "baseline" and not any(
            r.env == group.env and r.source == group.method for r in rows
        ):
            continue
        kept = _only_seeds(group, seeds)
        if kept is not None:
            mode = hint_use(kept.summaries[0])
            rows.append(Row(group.env, group.method, mode, kept))
    order = {source: i for i, source in enumerate(SOURCES)}
    return sorted(rows, key=lambda r: (r.env, order.get(r.source, 99), r.mode != "observation"))


def spread(values: list[float]) -> float:
    """The seeds' spread, the report's one helper (the sample standard deviation)."""
    return float(seed_sd(values))


def _cell(values: list[Any], scale: float = 1.0, digits: int = 1, *, frames: bool = False) -> str:
    """Mean ± spread of the known values; for frames to a threshold, a None is a seed that
    never reached it, elsewhere a figure the run did not measure."""
    known = [float(v) * scale for v in values if v is not None]
    missing = len(values) - len(known)
    if not known:
        return "never" if frames else "–"
    text = f"{np.mean(known):,.{digits}f} ± {spread(known):,.{digits}f}"
    return text + (f" ({missing} never)" if missing and frames else "")


def table(rows: list[Row], env: str) -> str:
    lines = [
        "| hints | hint use | seeds | final success % | frames to 50% | followed % "
        "| greedy, hints withheld % |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for r in (r for r in rows if r.env == env):
        lines.append(
            f"| {r.source} | {r.mode} | {len(r.group.runs)} | {_cell(r.success, 100)} "
            f"| {_cell(r.frames_to_50, 1, 0, frames=True)} "
            f"| {_cell(r.values('hint_followed'), 100)} "
            f"| {_cell(r.withheld, 100)} |"
        )
    return "\n".join(lines)


def _find(rows: list[Row], env: str, source: str, mode: str | None = None) -> list[Row]:
    return [
        r
        for r in rows
        if r.env.startswith(env) and r.source == source and (mode is None or r.mode == mode)
    ]


def targets(rows: list[Row]) -> list[str]:
    """Issue 26's targets, each with what the runs say."""
    out: list[str] = []
    baseline = {r.env: r for r in rows if r.source == "baseline"}
    for r in _find(rows, "BabyAI-PickupLoc", "oracle f=1"):
        mean = np.mean(r.success)
        out.append(
            f"- Oracle f=1 on PickupLoc, {r.mode}: {mean:.0%} final success at "
            f"{r.group.summaries[0]['frames']:,} frames "
            f"({'met' if mean >= 0.9 else 'not met'}: ≥ 90% within 500,000)."
        )
    for r in _find(rows, "BabyAI-PickupLoc", "oracle f=5"):
        base = baseline.get(r.env)
        budget = int(r.group.summaries[0]["frames"])
        reached: list[float] = [f for f in r.frames_to_50 if f is not None]
        base_reached = [] if base is None else [f for f in base.frames_to_50 if f is not None]
        if len(reached) < len(r.frames_to_50):
            out.append(
                f"- Oracle f=5 on PickupLoc, {r.mode}: 50% not reached by every seed in "
                f"{budget:,} frames (not met: target ≤ 1/5 of the baseline's frames)."
            )
            continue
        if base is not None and base_reached and len(base_reached) == len(base.frames_to_50):
            ratio = float(np.mean(reached) / np.mean(base_reached))
            verdict = f"{'met' if ratio <= 0.2 else 'not met'}: {ratio:.2f} of the baseline's"
        else:  # the baseline (or a seed of it) never got there: a bound on the ratio
            bound = float(np.mean(reached) / budget)
            verdict = (
                f"{'met' if bound <= 0.2 else 'not known'}: the baseline did not reach 50% "
                f"in {budget:,} frames on every seed, so the ratio is below {bound:.2f}"
            )
        out.append(
            f"- Oracle f=5 on PickupLoc, {r.mode}: 50% at {np.mean(reached):,.0f} frames "
            f"({verdict}; target ≤ 1/5 of the baseline's frames)."
        )
    for r in _find(rows, "BabyAI-GoToObj", "noisy q=1.0"):
        base = baseline.get(r.env)
        if base is None:
            continue
        cost = round(float(np.mean(base.success) - np.mean(r.success)) * 100, 1)
        out.append(
            f"- Always-wrong hints (noisy q=1.0) on GoToObj, {r.mode}: it costs {cost:.1f} "
            f"points against the baseline ({'met' if cost < 10 else 'not met'}: < 10)."
        )
    for r in _find(rows, "BabyAI-GoToObj", "random"):
        base = baseline.get(r.env)
        if base is None:
            continue
        gap = abs(np.mean(base.success) - np.mean(r.success))
        allowed = max(spread(base.success), spread(r.success))
        out.append(
            f"- Random hints on GoToObj, {r.mode}: {np.mean(r.success):.0%} against the "
            f"baseline's {np.mean(base.success):.0%} ("
            f"{'met' if gap <= allowed else 'not met'}: within the seeds' spread, "
            f"{allowed * 100:.1f} points)."
        )
    for r in _find(rows, "BabyAI-PickupLoc", "oracle f=5"):
        base = baseline.get(r.env)
        withheld = [w for w in r.withheld if w is not None]
        if base is None or not withheld:
            continue
        greedy = [w for w in base.withheld if w is not None]
        reference, kind = (greedy, "greedy") if greedy else (base.success, "rolling")
        good = np.mean(withheld) >= np.mean(reference)
        out.append(
            f"- Oracle f=5 on PickupLoc, {r.mode}, with the hints withheld: "
            f"{np.mean(withheld):.0%} greedy success against the baseline's "
            f"{np.mean(reference):.0%} {kind} ({'met' if good else 'not met'}: at least "
            "as good)."
        )
    return out


def llm_table(groups: list[Group]) -> str:
    """The LLM runs beside their baseline: success, and what the shown hints were worth on
    the states the agent visited (the share that matched the oracle, and the share the
    oracle's most common action would have matched)."""
    lines = [
        "| env | method | seeds | frames | final success % | frames to 50% | followed % "
        "| hints shown | hint = bot % | best constant % |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for g in groups:
        s = g.summaries
        quality = [x.get("hint_quality") or {} for x in s]
        shown = [q.get("shown") for q in quality]
        matched = [q.get("matched_oracle") for q in quality]
        constant = [(q.get("best_constant") or {}).get("share") for q in quality]
        lines.append(
            f"| {g.env.removeprefix('BabyAI-').removesuffix('-v0')} | {g.method} | {len(s)} "
            f"| {s[0]['frames']:,} | {_cell([x['final_success'] for x in s], 100)} "
            f"| {_cell([x['frames_to_success']['50'] for x in s], 1, 0, frames=True)} "
            f"| {_cell([x.get('hint_followed') for x in s], 100)} | {_cell(shown, 1, 0)} "
            f"| {_cell(matched, 100)} | {_cell(constant, 100)} |"
        )
    return "\n".join(lines)


def llm_targets(groups: list[Group]) -> list[str]:
    """Whether the LLM's runs beat the baseline beside them by more than the seeds' spread."""
    out: list[str] = []
    for env in sorted({g.env for g in groups}):
        base = next((g for g in groups if g.env == env and g.method == "baseline"), None)
        if base is None:
            continue
        b = [float(x["final_success"] or 0.0) for x in base.summaries]
        for g in (g for g in groups if g.env == env and g is not base):
            m = [float(x["final_success"] or 0.0) for x in g.summaries]
            gap = (np.mean(m) - np.mean(b)) * 100
            allowed = max(spread(b), spread(m)) * 100
            beats = gap > allowed
            out.append(
                f"- The embedded LLM ({g.method}) on {env.removeprefix('BabyAI-')}: "
                f"{np.mean(m):.0%} final success against the baseline's {np.mean(b):.0%}, "
                f"{gap:+.1f} points ({'met' if beats else 'not met'}: beyond the seeds' "
                f"spread, {allowed:.1f} points; {len(m)} seeds)."
            )
    return out


def write(runs_dir: Path, reference_dir: Path, doc: Path, llm_dir: Path | None = None) -> str:
    rows = load(runs_dir, reference_dir)
    if not rows:
        raise FileNotFoundError(f"no runs under {runs_dir}")
    parts: list[str] = []
    for env in sorted({r.env for r in rows}):
        short = env.removeprefix("BabyAI-").removesuffix("-v0")
        groups = [replace(r.group, method=r.label) for r in rows if r.env == env]
        image = plot_learning_curves(groups, doc.parent / f"hint-use-{short}.png", short)
        parts.append(f"### {short}\n\n{table(rows, env)}\n\n![{short}]({image.name})")
    llm = load_groups(llm_dir) if llm_dir is not None and llm_dir.exists() else []
    if llm:
        parts.append(f"### The embedded LLM with the prior\n\n{llm_table(llm)}")
    lines = targets(rows) + llm_targets(llm)
    body = "\n\n".join([*parts, "### Targets", "\n".join(lines)])
    text = doc.read_text() if doc.exists() else f"# How the agent takes a hint\n\n{BEGIN}\n{END}\n"
    head, rest = text.split(BEGIN, 1)
    doc.write_text(f"{head}{BEGIN}\n{body}\n{END}{rest.split(END, 1)[1]}")
    return body


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("--runs", type=Path, default=Path("results/hint_use"))
    parser.add_argument("--reference", type=Path, default=Path("results/minigrid"))
    parser.add_argument("--llm", type=Path, default=Path("results/hint_use_llm"))
    parser.add_argument("--doc", type=Path, default=Path("docs/hint-use.md"))
    args = parser.parse_args()
    print(write(args.runs, args.reference, args.doc, args.llm))


if __name__ == "__main__":
    main()
