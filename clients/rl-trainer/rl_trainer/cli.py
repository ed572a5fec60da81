"""``rl-trainer train | sweep | report | compress``: one CLI for every algorithm and hint source."""

from __future__ import annotations

import json
import logging
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import tyro

from rl_trainer.core.hint_quality import describe
from rl_trainer.core.local_server import ServerDidNotStart
from rl_trainer.running.checkpoints import OtherSettings
from rl_trainer.running.run import RunResult, train
from rl_trainer.train import TrainArgs
from rl_trainer.usage import (
    UsageError,
    check_choice_flags,
    check_nothing_ignored,
    check_train_args,
)


@dataclass
class SweepArgs:
    """Run a grid of env × method × seed from a YAML config (finished runs are skipped;
    half-finished ones resume from their last checkpoint)."""

    config: tyro.conf.Positional[Path]
    server: str | None = None
    """Hint server URL for the LLM runs; overrides the config's ``server``."""
    out: Path | None = None
    """Where the runs go; overrides the config's ``out`` (one per trainer replica)."""
    client_id: str | None = None
    """Sent as X-Client-Id by every run; overrides the config's ``client_id``."""
    ray: str | None = None
    """Run each run as a Ray task: ``--ray`` alone starts a local Ray, ``--ray ADDRESS``
    joins a cluster (``auto``, ``ray://host:10001``). Unset: the local process pool."""

    def overrides(self) -> dict[str, object]:
        given = {"server": self.server, "out": self.out, "client_id": self.client_id}
        return {k: v for k, v in given.items() if v is not None}


@dataclass
class ReportArgs:
    """Tables (final success, frames to thresholds) and plots for a folder of runs."""

    runs_dir: tyro.conf.Positional[Path]
    markdown: Path | None = None
    """Also write the results page there (thesis Tables 5.4-5.6 beside ours, bootstrap
    intervals, banded curves and the robustness plot in a folder named after it)."""
    configs: tuple[Path, ...] = ()
    """With --markdown: the sweep configs whose unfinished runs the page lists as pending."""
    intro: Path | None = None
    """With --markdown: hand-written markdown put first (how our settings differ)."""
    extended: tuple[Path, ...] = ()
    """With --markdown: folders of TicTacToe or Deal-or-No-Deal runs, a section each."""
    thesis_budget: Path | None = None
    """With --markdown: a folder of Minigrid runs at the thesis's own settings and budget
    (configs/thesis_budget.yaml's), a section of their own beside Tables 5.4-5.6."""
    student: Path | None = None
    """With --markdown: a folder of Minigrid runs whose LLM hints came through the server's
    student (configs/student_llm.yaml's), a section beside the grid's baseline."""
    matched: tuple[Path, ...] = ()
    """With --markdown: folders of runs evaluated at matched frames
    (configs/weaning_screen.yaml's, configs/weaning_grid_pickuploc.yaml's), a section first:
    hinted, hints withheld and the baseline side by side, each env and budget apart."""


@dataclass
class CompressArgs:
    """Compress finished runs' episodes.csv into episodes.csv.gz (reports, resumes and sweeps
    read either), so that long runs' logs stay light where results are committed."""

    runs_dir: tyro.conf.Positional[Path]
    over_mb: float = 1.0
    """Only logs larger than this many MB (a 100,000-frame run's is about 0.1 MB)."""


LOCAL_RAY = "local"


def _bare_ray_flag(argv: list[str]) -> list[str]:
    """``--ray`` without an address means a local Ray (tyro wants a value after it)."""
    out = list(argv)
    for i, arg in enumerate(out):
        if arg == "--ray" and (i + 1 == len(out) or out[i + 1].startswith("-")):
            out.insert(i + 1, LOCAL_RAY)
            break
    return out


def main() -> None:
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    argv = _bare_ray_flag(sys.argv[1:])
    try:
        check_choice_flags(argv)
        command = tyro.cli(
            Annotated[TrainArgs, tyro.conf.subcommand("train")]
            | Annotated[SweepArgs, tyro.conf.subcommand("sweep")]
            | Annotated[ReportArgs, tyro.conf.subcommand("report")]
            | Annotated[CompressArgs, tyro.conf.subcommand("compress")],
            args=argv,
        )
        run(command)
    except (UsageError, OtherSettings) as exc:
        # The user's input: one line, and the status argparse gives a bad flag.
        print(f"rl-trainer: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    except ServerDidNotStart as exc:
        print(f"rl-trainer: {exc}", file=sys.stderr)
        raise SystemExit(1) from None


def run(command: TrainArgs | SweepArgs | ReportArgs | CompressArgs) -> None:
    if isinstance(command, TrainArgs):
        check_train_args(command)
        check_nothing_ignored(command)
        for result in train(command):
            print_result(result, as_json=command.json)
    elif isinstance(command, SweepArgs):
        from rl_trainer.reporting.report import report
        from rl_trainer.running.sweep import sweep

        check_sweep(command)
        address = None if command.ray in (None, LOCAL_RAY) else command.ray
        runs = sweep(
            command.config,
            ray=command.ray is not None,
            ray_address=address,
            **command.overrides(),
        )
        print(report(runs[0].parents[2]) if runs else "no runs")
    elif isinstance(command, CompressArgs):
        from rl_trainer.running.runlog import compress_logs

        if not command.runs_dir.is_dir():
            raise UsageError(f"{command.runs_dir}: no such folder of runs")
        if command.over_mb < 0:
            raise UsageError(f"--over-mb {command.over_mb}: a size is at least 0")
        for packed in compress_logs(command.runs_dir, int(command.over_mb * 1_000_000)):
            print(f"compressed: {packed}")
    else:
        from rl_trainer.reporting.report import report

        if not command.runs_dir.is_dir():
            raise UsageError(f"{command.runs_dir}: no such folder of runs")
        print(report(command.runs_dir))
        if command.markdown is not None:
            from rl_trainer.reporting.results_page import results_page

            results_page(
                command.runs_dir,
                command.markdown,
                command.configs,
                command.intro,
                command.extended,
                command.thesis_budget,
                command.student,
                command.matched,
            )
            print(f"results page: {command.markdown}")


def print_result(result: RunResult, *, as_json: bool) -> None:
    """A run's end: the table and, when most hints were not shown, why (or, ``as_json``,
    summary.json and the hint quality in words); then where the plot and summary are."""
    if as_json:
        print(json.dumps(result.summary, indent=2))
        quality = result.summary.get("hint_quality")
        if quality:
            print(describe(quality))
    else:
        from rl_trainer.reporting.run_summary import print_summary

        print_summary(result)
        print(f"summary: {result.run_dir / 'summary.json'}")
    plot = result.run_dir / "learning_curve.png"
    if plot.exists():
        print(f"plot: {plot}")


def check_sweep(command: SweepArgs) -> None:
    """Every run of the sweep's grid, checked before the first starts."""
    import yaml

    from rl_trainer.running.sweep import SweepConfigError, load_runs

    if not command.config.is_file():
        raise UsageError(f"{command.config}: no such sweep config")
    try:
        runs, _ = load_runs(command.config, **command.overrides())
    except (SweepConfigError, yaml.YAMLError) as exc:
        raise UsageError(str(exc).replace("\n", " ")) from None
    except TypeError as exc:  # a setting whose value is of the wrong kind
        raise UsageError(f"{command.config}: {exc}") from None
    for args, _seed in runs:
        env = f", env {args.env}" if args.env else ""
        check_train_args(args, f"{command.config}: method {args.name or args.hints}{env}")


if __name__ == "__main__":
    main()
