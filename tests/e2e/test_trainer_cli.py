"""The README's main job, shortened: ``rl-trainer train --hints llm`` on the embedded model."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow


def test_the_main_job_trains_with_hints_from_the_embedded_model(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k != "HINT_BACKEND"}  # the real default
    command = [sys.executable, "-m", "rl_trainer.cli", "train", "--env", "BabyAI-GoToObj-v0"]
    command += ["--algo", "ppo", "--hints", "llm", "--hint-every", "4", "--n-envs", "2"]
    command += ["--frames", "256", "--out", str(tmp_path), "--no-progress"]
    done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    plot_line = done.stdout.strip().splitlines()[-1]
    assert plot_line.startswith("plot: ")
    assert Path(plot_line.removeprefix("plot: ")).stat().st_size > 0
    run_dir = Path(plot_line.removeprefix("plot: ")).parent
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["client"]["calls"] > 0
    assert summary["client"]["failures"] == {}
    assert summary["hint_available"] > 0  # hints from Gemma reached the agent
    assert json.loads((run_dir / "config.json").read_text())["hints"] == "llm"
