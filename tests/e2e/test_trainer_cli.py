"""The README's main job, shortened: ``rl-trainer train --hints llm``, then its printout."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

pytestmark = pytest.mark.slow


def main_job(tmp_path: Path, *extra: str) -> tuple[list[str], dict[str, Any], Path]:
    """Runs it; returns its printed lines, its summary and its run folder."""
    env = {k: v for k, v in os.environ.items() if k != "HINT_BACKEND"}  # the real default
    command = [sys.executable, "-m", "rl_trainer.cli", "train", "--env", "BabyAI-GoToObj-v0"]
    command += ["--algo", "ppo", "--hints", "llm", "--hint-every", "4", "--n-envs", "2"]
    command += ["--frames", "256", "--out", str(tmp_path), "--no-progress", "--json"]
    command += ["--hint-quality-sample", "1", *extra]  # every hint: a short run compares some
    done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    lines = done.stdout.strip().splitlines()
    plot_line = lines[-1]
    assert plot_line.startswith("plot: ")
    assert Path(plot_line.removeprefix("plot: ")).stat().st_size > 0
    run_dir = Path(plot_line.removeprefix("plot: ")).parent
    return lines, json.loads((run_dir / "summary.json").read_text()), run_dir


def test_the_main_job_trains_with_hints_from_the_embedded_model(tmp_path: Path) -> None:
    _, summary, run_dir = main_job(tmp_path)
    assert summary["client"]["calls"] > 0
    assert summary["client"]["failures"] == {}
    assert summary["hint_available"] > 0  # hints from Gemma reached the agent
    assert summary["hint_quality"]["shown"] > 0
    assert json.loads((run_dir / "config.json").read_text())["hints"] == "llm"


def test_after_the_summary_the_main_job_prints_the_hint_quality_it_saw(tmp_path: Path) -> None:
    lines, summary, _ = main_job(tmp_path, "--backend", "mock")
    quality = summary["hint_quality"]
    assert quality["shown"] > 0
    # The summary's JSON, then the hint quality in words, then the plot's path.
    assert lines[-3] == "}"
    assert lines[-2].startswith(f"hint quality: of {quality['shown']} hints shown, ")
    assert f"{100 * quality['matched_oracle']:.1f}% matched the oracle" in lines[-2]
    best = quality["best_constant"]
    assert f"always {best['action']!r}" in lines[-2]
    assert f"would have matched {100 * best['share']:.1f}%" in lines[-2]
