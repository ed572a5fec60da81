"""What results/ keeps of a run (its .gitignore): the files a report and a resumed sweep need,
the settings that made them, and nothing heavy."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
RUN = "results/some_sweep/BabyAI-GoToObj-v0/ppo-baseline/seed0"


def ignored(path: str) -> bool:
    done = subprocess.run(["git", "check-ignore", "-q", path], cwd=ROOT, check=False)
    assert done.returncode in (0, 1), "not a git checkout"
    return done.returncode == 0


@pytest.mark.skipif(
    shutil.which("git") is None or not (ROOT / ".git").exists(), reason="needs the git checkout"
)
def test_results_keep_a_runs_record_and_its_settings_and_leave_the_rest() -> None:
    for kept in ("summary.json", "episodes.csv", "episodes.csv.gz", "config.json"):
        assert not ignored(f"{RUN}/{kept}"), kept
    for left in ("learning_curve.png", "tb/events.out", "checkpoints/frame-1024.pt"):
        assert ignored(f"{RUN}/{left}"), left
