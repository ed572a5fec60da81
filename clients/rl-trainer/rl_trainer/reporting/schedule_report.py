"""The scheduling results page: hints asked against final success, per env and hint source.

    python -m rl_trainer.reporting.schedule_report results/scheduling [--doc docs/scheduling.md]

Reads every ``summary.json`` under the folder (a sweep of ``configs/scheduling.yaml``),
groups the runs by env and method, and writes a table (mean ± sample standard deviation
over seeds, ``rl_trainer.reporting.report.seed_sd``) and a plot of hints asked against final success
into the doc's results section.
A schedule meets the target when its mean final success is within the seeds' spread of
fixed f=1's (at least f=1's mean less the larger of the two standard deviations) with at
most half of f=1's hints.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rl_trainer.domains import domain_for_env
from rl_trainer.reporting.groups import mean_sd, seed_sd

BEGIN, END = "<!-- results:begin -->", "<!-- results:end -->"


def short_env(env: str) -> str:
    """The env's name in a table or a title (``TrainerDomain.short_env``)."""
    try:
        return domain_for_env(env).short_env(env)
    except ValueError:  # no registered domain owns it: as it is
        return env


@dataclass(frozen=True)
class Method:
    env: str
    source: str
    """The hint source (oracle, noisy)."""
    label: str
    hints: tuple[int, ...]
    success: tuple[float, ...]

    @property
    def schedule(self) -> str:
        return self.label.removeprefix(self.source).strip()


def load(runs_dir: Path) -> list[Method]:
    found: dict[tuple[str, str, str], list[dict[str, Any]]] = defaultdict(list)
    for path in sorted(runs_dir.rglob("summary.json")):
        summary = json.loads(path.read_text())
        if "schedule" not in summary:
            continue
        source = summary["method"].split()[0]
        found[(summary["env"], source, summary["method"])].append(summary)
    return [
        Method(
            env,
            source,
            label,
            tuple(int(s["schedule"]["asked"]) for s in runs),
            tuple(float(s["final_success"] or 0.0) for s in runs),
        )
        for (env, source, label), runs in sorted(found.items())
    ]


def _reference(methods: list[Method], env: str, source: str) -> Method | None:
    return next(
        (m for m in methods if m.env == env and m.source == source and m.schedule == "fixed f=1"),
        None,
    )


def verdict(method: Method, f1: Method | None) -> str:
    if f1 is None or method is f1:
        return ""
    spread = max(float(seed_sd(f1.success)), float(seed_sd(method.success)))
    same = np.mean(method.success) >= np.mean(f1.success) - spread
    half = np.mean(method.hints) <= 0.5 * np.mean(f1.hints)
    if same and half:
        return "met"
    why = [] if same else ["lower success"]
    why += [] if half else ["more than half the hints"]
    return "not met: " + ", ".join(why)


def table(methods: list[Method]) -> str:
    lines = [
        "| env | source | schedule | seeds | hints asked | vs fixed f=1 | final success | target |",
        "|---|---|---|---:|---:|---:|---:|---|",
    ]
    for m in methods:
        f1 = _reference(methods, m.env, m.source)
        share = np.mean(m.hints) / np.mean(f1.hints) if f1 else float("nan")
        lines.append(
            f"| {short_env(m.env)} | {m.source} | {m.schedule} "
            f"| {len(m.hints)} | {np.mean(m.hints):,.0f} | {share:.2f} "
            f"| {mean_sd(m.success, digits=2)} | {verdict(m, f1)} |"
        )
    return "\n".join(lines)


def plot(methods: list[Method], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = sorted({(m.env, m.source) for m in methods})
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.6), squeeze=False)
    for ax, (env, source) in zip(axes[0], panels, strict=True):
        for m in (m for m in methods if m.env == env and m.source == source):
            ax.errorbar(
                np.mean(m.hints) / 1000,
                np.mean(m.success),
                xerr=float(seed_sd(m.hints)) / 1000,
                yerr=float(seed_sd(m.success)),
                fmt="o",
                capsize=3,
                label=m.schedule,
            )
        ax.set_title(f"{short_env(env)}, {source}")
        ax.set_xlabel("hints asked (thousands)")
        ax.set_ylabel("final success (rolling)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write(runs_dir: Path, doc: Path) -> str:
    methods = load(runs_dir)
    if not methods:
        raise FileNotFoundError(f"no scheduled runs under {runs_dir}")
    image = plot(methods, doc.with_suffix(".png"))
    body = f"{table(methods)}\n\n![hints asked against final success]({image.name})"
    text = doc.read_text() if doc.exists() else f"# Scheduling\n\n{BEGIN}\n{END}\n"
    head, rest = text.split(BEGIN, 1)
    doc.write_text(f"{head}{BEGIN}\n{body}\n{END}{rest.split(END, 1)[1]}")
    return body


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs_dir", type=Path)
    parser.add_argument("--doc", type=Path, default=Path("docs/scheduling.md"))
    args = parser.parse_args()
    print(write(args.runs_dir, args.doc))


if __name__ == "__main__":
    main()
