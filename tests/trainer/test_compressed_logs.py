"""A finished run's log kept as episodes.csv.gz reads, reports and resumes as the plain one."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from rl_trainer.reporting.report import report
from rl_trainer.reporting.results_page import results_page
from rl_trainer.running.run import train
from rl_trainer.running.runlog import compress_logs, read_episodes
from rl_trainer.train import TrainArgs
from tests.trainer.test_results_page import ENV, fake_run


def runs(root: Path) -> Path:
    for seed in range(2):
        fake_run(root, "baseline", seed, [False] * 100 + [True] * 100)
        fake_run(root, "oracle f=1", seed, [True] * 200)
    return root


def test_reports_are_the_same_from_compressed_logs(tmp_path: Path) -> None:
    root = runs(tmp_path / "results")
    table = report(root)
    page = results_page(root, tmp_path / "before.md")
    plain = read_episodes(root / ENV / "ppo-baseline" / "seed0" / "episodes.csv")

    packed = compress_logs(root, over_bytes=0)

    assert len(packed) == 4
    assert not list(root.rglob("episodes.csv"))
    assert report(root) == table  # the same-experiment check hashes the log's own bytes too
    assert results_page(root, tmp_path / "before.md") == page
    assert read_episodes(root / ENV / "ppo-baseline" / "seed0" / "episodes.csv") == plain


def test_only_finished_logs_over_the_size_are_compressed_and_twice_gives_the_same_file(
    tmp_path: Path,
) -> None:
    root = runs(tmp_path / "results")
    unfinished = root / ENV / "ppo-baseline" / "seed1"
    (unfinished / "summary.json").unlink()  # still training: its log is being appended to
    small = root / ENV / "ppo-oracle_f1" / "seed0" / "episodes.csv"
    size = small.stat().st_size

    packed = compress_logs(root, over_bytes=size)  # the oracle's logs are no larger

    assert packed == [root / ENV / "ppo-baseline" / "seed0" / "episodes.csv.gz"]
    assert (unfinished / "episodes.csv").exists()
    assert small.exists()
    first = packed[0].read_bytes()
    packed[0].unlink()
    fake_run(tmp_path / "again", "baseline", 0, [False] * 100 + [True] * 100)
    [again] = compress_logs(tmp_path / "again", over_bytes=0)
    assert again.read_bytes() == first  # no time or name in the header


def test_the_command_compresses_and_refuses_a_missing_folder(tmp_path: Path) -> None:
    root = runs(tmp_path / "results")
    cli = [sys.executable, "-m", "rl_trainer.cli", "compress"]
    done = subprocess.run([*cli, str(root), "--over-mb", "0"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.count("compressed: ") == 4
    missing = subprocess.run([*cli, str(tmp_path / "none")], capture_output=True, text=True)
    assert missing.returncode == 2
    assert "no such folder of runs" in missing.stderr


def test_a_negative_size_is_a_usage_error(tmp_path: Path) -> None:
    cli = [sys.executable, "-m", "rl_trainer.cli", "compress", str(tmp_path), "--over-mb", "-1"]
    done = subprocess.run(cli, capture_output=True, text=True)
    assert done.returncode == 2
    assert "a size is at least 0" in done.stderr


@pytest.mark.slow
def test_a_compressed_finished_run_resumes_as_finished_and_a_new_run_replaces_its_log(
    tmp_path: Path,
) -> None:
    args = TrainArgs(frames=256, n_envs=2, out=tmp_path, progress=False, plot=False)
    args = replace(args, eval_every=0)
    [first] = train(args)
    log = first.run_dir / "episodes.csv"
    rows = read_episodes(log)
    [packed] = compress_logs(tmp_path, over_bytes=0)

    [again] = train(replace(args, resume=True))  # finished already: nothing is trained
    assert again.summary == first.summary
    assert packed.exists()
    assert not log.exists()

    [fresh] = train(args)  # without --resume, as asked, a new run replaces the old
    assert not packed.exists()  # else the stale log would sit beside the new one
    assert read_episodes(fresh.run_dir / "episodes.csv") == rows  # the same seed, here
