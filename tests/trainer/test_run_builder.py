"""Every entry point builds its runs through ``rl_trainer.running.run.Run``: a sweep's run
and train's run of the same settings are the same run, and a sweep's local hint server is
warmed up as train's is."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from rl_trainer.running import server as server_module
from rl_trainer.running.run import Run, train
from rl_trainer.running.settings import run_dir_for
from rl_trainer.running.sweep import load_runs, sweep
from rl_trainer.train import TrainArgs

SETTINGS: dict[str, Any] = {
    "env": "BabyAI-GoToObj-v0",
    "hints": "oracle",
    "hint_every": 5,
    "frames": 512,
    "n_envs": 2,
    "ppo_steps": 64,
    "eval_episodes": 2,
    "torch_threads": 1,
    "plot": False,
}


@pytest.mark.usefixtures("one_torch_thread")
def test_a_sweeps_run_and_trains_run_of_the_same_settings_write_the_same_episodes(
    tmp_path: Path,
) -> None:
    [trained] = train(TrainArgs(**SETTINGS, out=tmp_path / "train", progress=False))
    grid = tmp_path / "grid.yaml"
    lines = [f"{k}: {json.dumps(v)}" for k, v in SETTINGS.items() if k != "env"]
    grid.write_text(
        "\n".join([*lines, f"out: {tmp_path / 'sweep'}", "envs: [BabyAI-GoToObj-v0]"])
        + "\nmethods:\n  - {hints: oracle, hint_every: 5}\n"
    )
    [swept] = sweep(grid)
    episodes = (trained.run_dir / "episodes.csv").read_bytes()
    assert episodes.count(b"\n") > 5
    assert (swept / "episodes.csv").read_bytes() == episodes
    summaries = [json.loads((d / "summary.json").read_text()) for d in (trained.run_dir, swept)]
    for summary in summaries:
        summary["evaluation"].pop("wall_s")  # the only figure a busy machine moves
    assert summaries[0]["evaluation"] == summaries[1]["evaluation"]
    [(args, seed)], _ = load_runs(grid)
    assert Run(args, seed).run_dir == swept == run_dir_for(args, seed)
    assert swept.relative_to(tmp_path / "sweep") == trained.run_dir.relative_to(tmp_path / "train")


def test_a_sweeps_local_server_is_warmed_up_and_sets_its_runs_deadline(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    chosen: list[float] = []

    def choose(latency_s: float) -> int:
        chosen.append(latency_s)
        return 7_777

    # The warm-up runs in the sweep's own process; its runs, in others, get its deadline.
    monkeypatch.setattr(server_module, "choose_deadline_ms", choose)
    grid = tmp_path / "grid.yaml"
    grid.write_text(
        "methods: [{hints: llm}]\nbackend: mock\nframes: 128\nn_envs: 2\nppo_steps: 64\n"
        f"plot: false\neval_episodes: 0\ntorch_threads: 1\nout: {tmp_path}\n"
    )
    [run] = sweep(grid)
    assert len(chosen) == 1
    config = json.loads((run / "config.json").read_text())
    assert config["deadline_ms"] == 7_777
