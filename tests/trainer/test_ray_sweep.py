"""``rl-trainer sweep --ray``: runs as Ray tasks on a local Ray started here, gathered to out."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest

from rl_trainer.cli import _bare_ray_flag
from rl_trainer.running.ray_sweep import cpus_for
from rl_trainer.running.sweep import SweepFailed, sweep
from rl_trainer.train import TrainArgs

ray = pytest.importorskip(
    "ray", reason="Ray is the optional extra 'ray' (pip install 'hintrl[ray]'); not installed"
)

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def local_ray() -> Iterator[None]:
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def _config(tmp_path: Path, envs: str = "[BabyAI-GoToObj-v0]") -> Path:
    config = tmp_path / "sweep.yaml"
    config.write_text(
        f"out: {tmp_path / 'runs'}\nframes: 256\nn_envs: 2\nplot: false\nseeds: [0, 1]\n"
        f"envs: {envs}\nmethods:\n  - {{hints: none}}\n  - {{hints: oracle, hint_every: 5}}\n"
    )
    return config


@pytest.mark.usefixtures("local_ray")
def test_ray_tasks_run_the_grid_into_out_once(tmp_path: Path) -> None:
    runs = sweep(_config(tmp_path), ray=True)
    assert len(runs) == 4
    for run in runs:
        assert run.is_relative_to(tmp_path / "runs")  # gathered from the task's scratch
        summary = json.loads((run / "summary.json").read_text())
        assert summary["episodes"] == len((run / "episodes.csv").read_text().splitlines()) - 1
        assert summary["torch_threads"] == 1  # one CPU reserved, one thread used
        assert json.loads((run / "config.json").read_text())["out"] == str(tmp_path / "runs")
    stamps = [(r / "summary.json").stat().st_mtime_ns for r in runs]
    assert sweep(_config(tmp_path), ray=True) == runs  # resumable: nothing runs twice
    assert [(r / "summary.json").stat().st_mtime_ns for r in runs] == stamps


@pytest.mark.usefixtures("local_ray")
def test_a_failing_ray_task_is_reported_and_the_others_are_kept(tmp_path: Path) -> None:
    config = _config(tmp_path, "[BabyAI-GoToObj-v0, BabyAI-NoSuchLevel-v0]")
    with pytest.raises(SweepFailed) as failed:
        sweep(config, ray=True)
    assert len(failed.value.failures) == 4
    assert all("NoSuchLevel" in str(run) for run in failed.value.failures)
    good = sorted((tmp_path / "runs" / "BabyAI-GoToObj-v0").rglob("summary.json"))
    assert len(good) == 4


def test_cpus_per_task_follow_the_thread_setting() -> None:
    assert cpus_for(TrainArgs(torch_threads=3)) == 3
    assert cpus_for(TrainArgs()) == 1
    assert cpus_for(TrainArgs(torch_threads=0)) == 1


def test_a_bare_ray_flag_means_a_local_ray() -> None:
    assert _bare_ray_flag(["sweep", "c.yaml", "--ray"]) == ["sweep", "c.yaml", "--ray", "local"]
    assert _bare_ray_flag(["sweep", "--ray", "--out", "x"])[1:3] == ["--ray", "local"]
    assert _bare_ray_flag(["sweep", "--ray", "auto"]) == ["sweep", "--ray", "auto"]
