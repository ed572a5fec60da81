"""Compare rerun runs with committed ones, episode by episode.

Each run folder under RERUN (env/method/seedN) is matched with the same path under REFERENCE,
and their episodes.csv files are read side by side: the first episode that differs, and both
runs' final success (the last 100 episodes); then, per env and method, the final success over
the seeds, rerun beside committed.

    python benchmarks/rerun_match.py results/observation_rerun results/minigrid
"""

from __future__ import annotations

import argparse
import csv
import io
from pathlib import Path

from rl_trainer.running.runlog import log_bytes, read_episodes, summarize

Episode = dict[str, str]


def read(log: Path) -> list[Episode]:
    """A run's episodes as its log's rows (plain or compressed: ``runlog.log_bytes``)."""
    return list(csv.DictReader(io.StringIO(log_bytes(log).decode(), newline="")))


def first_difference(new: list[Episode], old: list[Episode]) -> int | None:
    """The index of the first episode that differs in a column both logs have, or None when
    none does and both have as many episodes."""
    for i, (a, b) in enumerate(zip(new, old, strict=False)):
        if any(a[k] != b[k] for k in b.keys() & a.keys()):
            return i
    return None if len(new) == len(old) else min(len(new), len(old))


def final_success(episodes: list[Episode], window: int = 100) -> float:
    last = episodes[-window:]
    return sum(e["success"] == "True" for e in last) / max(len(last), 1)


def mean_sd(values: list[float]) -> str:
    mean = sum(values) / len(values)
    if len(values) == 1:
        return f"{100 * mean:.1f}"
    sd = (sum((v - mean) ** 2 for v in values) / (len(values) - 1)) ** 0.5
    return f"{100 * mean:.1f} ± {100 * sd:.1f}"


def frames_cell(values: list[int | None]) -> str:
    """The mean frames to 50% over the seeds that reached it past the first window, and how
    many did not."""
    reached = [v for v in values if v is not None]
    cell = f"{sum(reached) / len(reached):,.0f}" if reached else "–"
    missing = len(values) - len(reached)
    return f"{cell} ({missing} not)" if missing else cell


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("rerun", type=Path)
    parser.add_argument("reference", type=Path)
    args = parser.parse_args()
    finals: dict[tuple[str, str], tuple[list[float], list[float]]] = {}
    to_half: dict[tuple[str, str], tuple[list[int | None], list[int | None]]] = {}
    print("| run | episodes new/old | first difference (episode, frames) | final new/old |")
    print("|---|---:|---|---:|")
    for summary in sorted(args.rerun.rglob("summary.json")):
        run = summary.parent.relative_to(args.rerun)
        log, old_log = summary.parent / "episodes.csv", args.reference / run / "episodes.csv"
        if not (args.reference / run / "summary.json").exists():
            continue
        new, old = read(log), read(old_log)
        at = first_difference(new, old)
        frames = None if at is None else int(old[min(at, len(old) - 1)]["frames"])
        where = "none: identical" if frames is None else f"{at}, {frames:,}"
        final = f"{final_success(new):.2f}/{final_success(old):.2f}"
        print(f"| {run} | {len(new):,}/{len(old):,} | {where} | {final} |")
        pair = finals.setdefault((run.parts[0], run.parts[1]), ([], []))
        pair[0].append(final_success(new))
        pair[1].append(final_success(old))
        halves = to_half.setdefault((run.parts[0], run.parts[1]), ([], []))
        for side, path in zip(halves, (log, old_log), strict=True):
            side.append(summarize(read_episodes(path))["frames_to_success"]["50"])
    print()
    print(
        "| env | method | seeds | final success, rerun % | committed % | rerun − committed "
        "| frames to 50%, rerun | committed |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for (env, method), (new_finals, old_finals) in sorted(finals.items()):
        gap = 100 * (sum(new_finals) - sum(old_finals)) / len(new_finals)
        new_half, old_half = (frames_cell(f) for f in to_half[(env, method)])
        print(
            f"| {env} | {method} | {len(new_finals)} | {mean_sd(new_finals)} "
            f"| {mean_sd(old_finals)} | {gap:+.1f} | {new_half} | {old_half} |"
        )


if __name__ == "__main__":
    main()
