"""The hint-use results page: how the agent takes a hint, against the baseline.

    python -m rl_trainer.reporting.hint_use_report [--runs results/hint_use]
        [--reference results/minigrid] [--llm results/hint_use_llm]
        [--decay results/hint_use_decay] [--heldout results/hint_use_heldout]
        [--grid results/hint_use_grid]

Reads the runs of ``configs/hint_use_screen.yaml`` (``--runs``) and, for the baseline and the
observation mode (the thesis's method), the committed Minigrid grid's runs at the same
settings (``--reference``), on the seeds both have; the prior with its head start falling
(``--decay``, ``configs/hint_use_decay.yaml``) joins the screen's rows. Writes a table per
env (mean ± sample standard deviation over seeds), the LLM runs (``--llm``) with what their
hints were worth, the issue's targets with a verdict each, and one plot of learning curves
per env into ``docs/hint-use.md``'s results section. Two more sections, each skipped where
its folder is absent: the default ``--hint-use`` chosen on a held-out seed (``--heldout``, by
``rl_trainer.reporting.hint_use_default``'s rule, recorded as the line
``tests/test_defaults.py`` reads), and the prior's full grid (``--grid``) with its tables,
curves and targets. Each names the runs of its config (``--heldout-config``,
``--grid-config``) that have not finished, so a page written mid-sweep says what it lacks.
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from rl_trainer.reporting import hint_use_default
from rl_trainer.reporting.report import (
    Group,
    hint_use,
    load_groups,
    plot_learning_curves,
    seed_sd,
    withheld_success,
)
from rl_trainer.running.runlog import frames_to_success, read_episodes, with_first_window

BEGIN, END = "<!-- results:begin -->", "<!-- results:end -->"
SOURCES = ("baseline", "oracle f=1", "oracle f=5", "noisy q=1.0", "random")
"""The reference grid's methods that the screen compares with."""
MODES = ("observation", "prior", "kickstart", "prior+kickstart")
"""``--hint-use``'s modes in the order the pages list them (the thesis's first)."""


def source_order(source: str) -> tuple[int, float, str]:
    """Baseline, the oracle by cadence, the noisy oracle by its noise, random hints."""
    for rank, prefix in enumerate(("baseline", "oracle f=", "noisy q=", "random")):
        if source.startswith(prefix):
            number = source.removeprefix(prefix).split(" ")[0]
            try:
                return rank, float(number), source
            except ValueError:
                return rank, 0.0, source
    return 9, 0.0, source


def base_mode(label: str) -> str:
    """The ``--hint-use`` mode of a table's mode label."""
    return label.split(" (", 1)[0]


def mode_order(mode: str) -> tuple[int, str]:
    base = base_mode(mode)
    return (MODES.index(base) if base in MODES else len(MODES)), mode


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
        """The seeds' frames to 50% in training, but those that had it by their first
        window (a floor set by the window, not a figure: ``early_50``)."""
        return frames_to_success(self.group.summaries, "50")[0]

    @property
    def early_50(self) -> int:
        return frames_to_success(self.group.summaries, "50")[1]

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


_MODE_WORDS = re.compile(
    r" (observation|prior\+kickstart|prior|kickstart)( state)?( d=\S+)?( floor=\S+)?$"
)
"""A sweep method's trailing mode words (``oracle f=5 prior d=0.1``): its source is the rest."""


def mode_label(mode: str, settings: Mapping[str, Any]) -> str:
    """A ``--hint-use`` mode as the tables name it, with the prior's variant from the run's
    settings (``TrainArgs`` fields: a state gate, a head start that falls)."""
    if mode.startswith("prior"):
        if settings.get("prior_gate") == "state":
            mode += " (state gate)"
        if decay := settings.get("prior_decay") or 0.0:
            mode += f" (decay {decay:g})"
        if (floor := settings.get("prior_floor")) is not None:
            mode += f" (floor {floor:g})"
    return mode


def _split(method: str, mode: str, settings: Mapping[str, Any]) -> tuple[str, str]:
    """A method label's hint source and the mode as the tables name it."""
    return _MODE_WORDS.sub("", method), mode_label(mode, settings)


def load(runs_dir: Path, reference_dir: Path | None = None) -> list[Row]:
    """The runs of ``runs_dir``, and where ``reference_dir`` is given, its baseline and its
    runs of the same sources on the same envs and seeds."""
    screened = load_groups(runs_dir)
    rows: list[Row] = []
    for group in screened:
        first = group.summaries[0]
        source, label = _split(group.method, hint_use(first), first.get("config") or {})
        rows.append(Row(group.env, source, label, group))
    envs = {row.env for row in rows}
    seeds = {_seed(r) for row in rows for r in row.group.runs}
    own = {(row.env, row.source, row.mode) for row in rows}
    for group in load_groups(reference_dir) if reference_dir is not None else []:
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
    return sorted(rows, key=lambda r: (r.env, source_order(r.source), r.mode != "observation"))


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
    text = f"{np.mean(known):,.{digits}f}"
    if len(known) > 1:  # one seed has no spread to show
        text += f" ± {spread(known):,.{digits}f}"
    return text + (f" ({missing} never)" if missing and frames else "")


def table(rows: list[Row], env: str) -> str:
    lines = [
        "| hints | hint use | seeds | final success % | frames to 50% | followed % "
        "| greedy, hints withheld % |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for r in (r for r in rows if r.env == env):
        # Seeds all at the window's floor have no figure, which is not "never".
        to_50 = _cell(r.frames_to_50, 1, 0, frames=True) if r.frames_to_50 else ""
        lines.append(
            f"| {r.source} | {r.mode} | {len(r.group.runs)} | {_cell(r.success, 100)} "
            f"| {with_first_window(to_50, r.early_50)} "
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


def short(env: str) -> str:
    return env.removeprefix("BabyAI-").removesuffix("-v0")


def _seeds(r: Row, base: Row | None = None) -> str:
    """The seeds a verdict rests on: the row's, and the baseline's it is compared with."""
    n = len(r.group.runs)
    text = f"{n} seed{'s' if n != 1 else ''}"
    return text if base is None else f"{text}, the baseline's {len(base.group.runs)}"


def oracle_f1_target(r: Row) -> str:
    mean = np.mean(r.success)
    return (
        f"- Oracle f=1 on {short(r.env)}, {r.mode}: {mean:.0%} final success at "
        f"{r.group.summaries[0]['frames']:,} frames "
        f"({'met' if mean >= 0.9 else 'not met'}: ≥ 90% within 500,000; {_seeds(r)})."
    )


def oracle_f5_target(r: Row, base: Row | None) -> str:
    """50% success in at most a fifth of the baseline's frames; where the baseline (or a seed
    of it) never got there, a bound on the ratio by the budget."""
    budget = int(r.group.summaries[0]["frames"])
    reached: list[float] = [f for f in r.frames_to_50 if f is not None]
    base_reached = [] if base is None else [f for f in base.frames_to_50 if f is not None]
    if r.early_50:
        return (
            f"- Oracle f=5 on {short(r.env)}, {r.mode}: 50% by the first 100-episode window "
            f"on {r.early_50} of {len(r.group.summaries)} seeds, a floor set by the window "
            f"and not a figure to compare (training episodes; the evaluation at matched "
            f"frames is the measure; {_seeds(r, base)})."
        )
    if len(reached) < len(r.frames_to_50):
        return (
            f"- Oracle f=5 on {short(r.env)}, {r.mode}: 50% not reached by every seed in "
            f"{budget:,} frames (not met: target ≤ 1/5 of the baseline's frames; "
            f"{_seeds(r, base)})."
        )
    if base is not None and base_reached and len(base_reached) == len(base.frames_to_50):
        ratio = float(np.mean(reached) / np.mean(base_reached))
        verdict = f"{'met' if ratio <= 0.2 else 'not met'}: {ratio:.2f} of the baseline's"
    else:  # the baseline (or a seed of it) never got there: a bound on the ratio
        bound = float(np.mean(reached) / budget)
        verdict = (
            f"{'met' if bound <= 0.2 else 'not known'}: the baseline did not reach 50% "
            f"in {budget:,} frames on every seed, so the ratio is below {bound:.2f}"
        )
    return (
        f"- Oracle f=5 on {short(r.env)}, {r.mode}: 50% at {np.mean(reached):,.0f} frames "
        f"({verdict}; target ≤ 1/5 of the baseline's frames; {_seeds(r, base)})."
    )


def wrong_hints_target(r: Row, base: Row) -> str:
    cost = round(float(np.mean(base.success) - np.mean(r.success)) * 100, 1)
    return (
        f"- Always-wrong hints (noisy q=1.0) on {short(r.env)}, {r.mode}: it costs "
        f"{cost:.1f} points against the baseline ({'met' if cost < 10 else 'not met'}: "
        f"< 10; {_seeds(r, base)})."
    )


def random_hints_target(r: Row, base: Row) -> str:
    gap = abs(np.mean(base.success) - np.mean(r.success))
    allowed = max(spread(base.success), spread(r.success))
    return (
        f"- Random hints on {short(r.env)}, {r.mode}: {np.mean(r.success):.0%} against the "
        f"baseline's {np.mean(base.success):.0%} ("
        f"{'met' if gap <= allowed else 'not met'}: within the seeds' spread, "
        f"{allowed * 100:.1f} points; {_seeds(r, base)})."
    )


def withheld_target(r: Row, base: Row) -> str | None:
    """The greedy success with the hints withheld against the baseline's greedy success
    (its rolling success where it has no greedy figure); None where nothing was measured."""
    withheld = [w for w in r.withheld if w is not None]
    if not withheld:
        return None
    greedy = [w for w in base.withheld if w is not None]
    reference, kind = (greedy, "greedy") if greedy else (base.success, "rolling")
    good = np.mean(withheld) >= np.mean(reference)
    n = len(withheld)
    return (
        f"- Oracle f=5 on {short(r.env)}, {r.mode}, with the hints withheld: "
        f"{np.mean(withheld):.0%} greedy success against the baseline's "
        f"{np.mean(reference):.0%} {kind} ({'met' if good else 'not met'}: at least "
        f"as good; {n} seed{'s' if n != 1 else ''}, the baseline's {len(reference)})."
    )


def targets(rows: list[Row]) -> list[str]:
    """Issue 26's targets on the screen, each with what the runs say."""
    baseline = {r.env: r for r in rows if r.source == "baseline"}
    out = [oracle_f1_target(r) for r in _find(rows, "BabyAI-PickupLoc", "oracle f=1")]
    out += [
        oracle_f5_target(r, baseline.get(r.env))
        for r in _find(rows, "BabyAI-PickupLoc", "oracle f=5")
    ]
    for source, target in (("noisy q=1.0", wrong_hints_target), ("random", random_hints_target)):
        out += [
            target(r, baseline[r.env])
            for r in _find(rows, "BabyAI-GoToObj", source)
            if r.env in baseline
        ]
    for r in _find(rows, "BabyAI-PickupLoc", "oracle f=5"):
        line = withheld_target(r, baseline[r.env]) if r.env in baseline else None
        out += [line] if line else []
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


@dataclass(frozen=True)
class NotRun:
    """Runs of a config without a finished summary: one env, source and mode, its seeds and
    the frames each has logged so far (None: not started)."""

    env: str
    source: str
    mode: str
    seeds: tuple[tuple[int, int | None], ...]

    @property
    def label(self) -> str:
        hints = self.source if self.source == "baseline" else f"{self.source}, {self.mode}"
        seeds = ", ".join(
            f"{seed}" + ("" if frames is None else f" (under way: {frames:,} frames)")
            for seed, frames in self.seeds
        )
        return f"{short(self.env)} {hints}, seed{'s' if len(self.seeds) > 1 else ''} {seeds}"


def not_run(config: Path | None, out: Path) -> list[NotRun] | None:
    """The runs of ``config``, written to ``out``, that have not finished; None without a
    config to say what should be there."""
    if config is None or not config.exists():
        return None
    from rl_trainer.running.settings import env_label, method_label, run_dir_for
    from rl_trainer.running.sweep import load_runs, pending

    runs, _ = load_runs(config, out=out)
    found: dict[tuple[str, str, str], list[tuple[int, int | None]]] = {}
    for args, seed in pending(runs):
        mode = "–" if args.hints == "none" else args.hint_use
        source, label = _split(method_label(args), mode, vars(args))
        log = run_dir_for(args, seed) / "episodes.csv"
        episodes = read_episodes(log) if log.exists() else []
        frames = episodes[-1].frames if episodes else (0 if log.exists() else None)
        found.setdefault((env_label(args), source, label), []).append((seed, frames))
    return [NotRun(*key, tuple(seeds)) for key, seeds in found.items()]


def _not_run_text(missing: list[NotRun] | None, config: Path | None) -> str:
    """What the section lacks; nothing where no config says what it should have."""
    if missing is None:
        return ""
    if not missing:
        return f"Every run of `{config}` has finished."
    runs = sum(len(m.seeds) for m in missing)
    return f"Not finished yet ({runs} run{'s' if runs != 1 else ''} of `{config}`): " + (
        "; ".join(m.label for m in missing) + "."
    )


def _pct(value: float) -> str:
    return f"{value * 100:.1f}"


def _points(value: float) -> str:
    return f"{value:+.1f}".replace("-", "−")


def _gain(row: Row, base: Row) -> float | None:
    """The row's final success minus the baseline's on the same seeds, in points (mean over
    the seeds both have; None where they share none)."""
    base_by_seed = dict(zip(map(_seed, base.group.runs), base.success, strict=True))
    paired = [
        success - base_by_seed[seed]
        for seed, success in zip(map(_seed, row.group.runs), row.success, strict=True)
        if seed in base_by_seed
    ]
    return round(float(np.mean(paired)) * 100, 1) if paired else None


@dataclass(frozen=True)
class HeldOut:
    """The held-out runs as the rule reads them: per source (env and hint source), per
    ``--hint-use`` mode, the run (None: not finished) and its gain over the baseline."""

    rows: list[Row]
    sources: list[tuple[str, str]]
    modes: list[str]

    def name(self, env: str, source: str) -> str:
        return f"{short(env)} {source}"

    def row(self, env: str, source: str, mode: str) -> Row | None:
        return next(
            (r for r in self.rows if (r.env, r.source, r.mode) == (env, source, mode)), None
        )

    def baseline(self, env: str) -> Row | None:
        return next((r for r in self.rows if r.env == env and r.source == "baseline"), None)

    def gains(self) -> dict[str, dict[str, float | None]]:
        """Per source, per mode: the gain in points; None where the mode has not run there
        (or no baseline has), so that a mode is not judged on the sources it has alone."""
        out: dict[str, dict[str, float | None]] = {}
        for env, source in self.sources:
            base = self.baseline(env)
            per_mode = out.setdefault(self.name(env, source), {})
            for mode in self.modes:
                row = self.row(env, source, mode)
                per_mode[mode] = None if row is None or base is None else _gain(row, base)
        return out


def held_out(rows: list[Row], missing: list[NotRun] | None) -> HeldOut:
    """The sources and modes of the finished runs and of those still to finish."""
    keys = {(r.env, r.source, r.mode) for r in rows} | {
        (m.env, m.source, m.mode) for m in missing or []
    }
    sources = sorted(
        {(env, source) for env, source, _ in keys if source != "baseline"},
        key=lambda k: (k[0], source_order(k[1])),
    )
    modes = sorted({mode for _, _, mode in keys if base_mode(mode) in MODES}, key=mode_order)
    if hint_use_default.FALLBACK not in modes:
        modes.insert(0, hint_use_default.FALLBACK)
    return HeldOut(rows, sources, modes)


def heldout_section(rows: list[Row], missing: list[NotRun] | None, config: Path | None) -> str:
    """The held-out seed's table (source × mode: final success and its gain over the
    baseline), the rule, its verdict and the line that records it."""
    data = held_out(rows, missing)
    gains = data.gains()
    modes = data.modes
    choice = hint_use_default.choose(gains, modes)
    seeds = sorted({_seed(run) for r in rows for run in r.group.runs})
    lines = [
        "| source | baseline % | " + " | ".join(modes) + " |",
        "|---|---:|" + "---:|" * len(modes),
    ]
    for env, source in data.sources:
        base = data.baseline(env)
        cells = []
        for mode in modes:
            row = data.row(env, source, mode)
            gain = gains[data.name(env, source)][mode]
            if row is None:
                cells.append("not run")
            else:
                tail = f" ({_points(gain)})" if gain is not None else " (no baseline)"
                cells.append(f"{_pct(float(np.mean(row.success)))}{tail}")
        base_cell = _pct(float(np.mean(base.success))) if base is not None else "not run"
        lines.append(f"| {data.name(env, source)} | {base_cell} | " + " | ".join(cells) + " |")
    lines.append(
        "| mean gain | | "
        + " | ".join(_points(choice.mean_gain[m]) if m in choice.mean_gain else "–" for m in modes)
        + " |"
    )
    verdicts = [
        f"- {m}: mean gain {_points(choice.mean_gain[m]) if m in choice.mean_gain else '–'} "
        f"points; {'not eligible: ' + choice.excluded[m] if m in choice.excluded else 'eligible'}."
        for m in modes
    ]
    if all(m in choice.excluded for m in modes if m != hint_use_default.FALLBACK):
        why = "no mode other than observation is eligible, so observation (the thesis's method)"
    else:
        why = (
            "the eligible mode with the largest mean gain "
            f"({_points(choice.mean_gain[choice.mode])} points)"
        )
    missing_text = _not_run_text(missing, config)
    provisional = (
        " Provisional: the held-out runs listed below have not all finished." if missing else ""
    )
    parts = [
        "### Choosing the default on a held-out seed",
        f"Seed{'s' if len(seeds) != 1 else ''} {', '.join(map(str, seeds)) or 'none yet'}, "
        "which the screen never ran. Each cell: final success %, and in brackets its gain "
        "over the baseline on the same seed, in points.",
        "\n".join(lines),
        f"The rule (`{hint_use_default.__name__}`): a mode's gain on a source is its final "
        "success minus the baseline's on the same seed; a mode is eligible when it ran on "
        f"every source and costs none of them {hint_use_default.ROBUSTNESS:.0f} points or "
        "more (the robustness target: always-wrong hints cost < 10 points); the default is "
        "the eligible mode with the largest mean gain over the sources, and observation (the "
        "thesis's method) where no other mode is eligible.",
        "\n".join(verdicts),
        f"**The default: `{choice.mode}`**, {why}.{provisional}",
        choice.record,
    ]
    return "\n\n".join([*parts, *([missing_text] if missing_text else [])])


def grid_targets(rows: list[Row]) -> list[str]:
    """Issue 26's targets on the full grid: the oracle at f=1 on PickupLoc; on every env,
    the oracle at f=5 against the baseline's frames and with the hints withheld, and what
    always-wrong and random hints cost."""
    baseline = {r.env: r for r in rows if r.source == "baseline"}
    out = [oracle_f1_target(r) for r in _find(rows, "BabyAI-PickupLoc", "oracle f=1")]
    for env in sorted({r.env for r in rows}):
        base = baseline.get(env)
        out += [oracle_f5_target(r, base) for r in _find(rows, env, "oracle f=5")]
        if base is None:
            out.append(f"- {short(env)}: no baseline has finished; its other targets wait.")
            continue
        out += [wrong_hints_target(r, base) for r in _find(rows, env, "noisy q=1.0")]
        out += [random_hints_target(r, base) for r in _find(rows, env, "random")]
        for r in _find(rows, env, "oracle f=5"):
            line = withheld_target(r, base)
            out += [line] if line else []
    return out


def grid_section(
    rows: list[Row], doc: Path, missing: list[NotRun] | None, config: Path | None
) -> str:
    """The prior's full grid: a table and learning curves per env, and the targets."""
    seeds = sorted({_seed(run) for r in rows for run in r.group.runs})
    parts = [
        "### The full grid (prior)",
        f"Seeds {', '.join(map(str, seeds)) or 'none yet'}; mean ± sample standard deviation "
        "over the seeds each row has (its seeds column).",
    ]
    for env in sorted({r.env for r in rows}):
        name = short(env)
        groups = [replace(r.group, method=r.label) for r in rows if r.env == env]
        image = plot_learning_curves(groups, doc.parent / f"hint-use-grid-{name}.png", name)
        parts.append(f"#### {name}\n\n{table(rows, env)}\n\n![{name}, full grid]({image.name})")
    lines = grid_targets(rows)
    parts += ["#### Targets on the full grid", "\n".join(lines) or "No finished runs yet."]
    missing_text = _not_run_text(missing, config)
    return "\n\n".join([*parts, *([missing_text] if missing_text else [])])


def write(
    runs_dir: Path,
    reference_dir: Path,
    doc: Path,
    llm_dir: Path | None = None,
    *,
    decay_dir: Path | None = None,
    heldout_dir: Path | None = None,
    heldout_config: Path | None = None,
    grid_dir: Path | None = None,
    grid_config: Path | None = None,
) -> str:
    rows = load(runs_dir, reference_dir)
    if not rows:
        raise FileNotFoundError(f"no runs under {runs_dir}")
    if decay_dir is not None and decay_dir.exists():
        # the prior with its head start falling, beside the screen's prior on the same seeds
        rows = sorted(
            rows + load(decay_dir),
            key=lambda r: (r.env, source_order(r.source), r.mode != "observation"),
        )
    parts: list[str] = []
    for env in sorted({r.env for r in rows}):
        name = short(env)
        groups = [replace(r.group, method=r.label) for r in rows if r.env == env]
        image = plot_learning_curves(groups, doc.parent / f"hint-use-{name}.png", name)
        parts.append(f"### {name}\n\n{table(rows, env)}\n\n![{name}]({image.name})")
    llm = load_groups(llm_dir) if llm_dir is not None and llm_dir.exists() else []
    if llm:
        parts.append(f"### The embedded LLM with the prior\n\n{llm_table(llm)}")
    lines = targets(rows) + llm_targets(llm)
    parts += ["### Targets", "\n".join(lines)]
    if heldout_dir is not None and heldout_dir.exists():
        missing = not_run(heldout_config, heldout_dir)
        parts.append(heldout_section(load(heldout_dir), missing, heldout_config))
    if grid_dir is not None and grid_dir.exists():
        missing = not_run(grid_config, grid_dir)
        parts.append(grid_section(load(grid_dir), doc, missing, grid_config))
    body = "\n\n".join(parts)
    text = doc.read_text() if doc.exists() else f"# How the agent takes a hint\n\n{BEGIN}\n{END}\n"
    head, rest = text.split(BEGIN, 1)
    doc.write_text(f"{head}{BEGIN}\n{body}\n{END}{rest.split(END, 1)[1]}")
    return body


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("--runs", type=Path, default=Path("results/hint_use"))
    parser.add_argument("--reference", type=Path, default=Path("results/minigrid"))
    parser.add_argument("--llm", type=Path, default=Path("results/hint_use_llm"))
    parser.add_argument("--decay", type=Path, default=Path("results/hint_use_decay"))
    parser.add_argument("--heldout", type=Path, default=Path("results/hint_use_heldout"))
    parser.add_argument(
        "--heldout-config", type=Path, default=Path("configs/hint_use_heldout.yaml")
    )
    parser.add_argument("--grid", type=Path, default=Path("results/hint_use_grid"))
    parser.add_argument("--grid-config", type=Path, default=Path("configs/hint_use_grid.yaml"))
    parser.add_argument("--doc", type=Path, default=Path("docs/hint-use.md"))
    args = parser.parse_args()
    body = write(
        args.runs,
        args.reference,
        args.doc,
        args.llm,
        decay_dir=args.decay,
        heldout_dir=args.heldout,
        heldout_config=args.heldout_config,
        grid_dir=args.grid,
        grid_config=args.grid_config,
    )
    print(body)


if __name__ == "__main__":
    main()
