"""Short real training runs: every algorithm, every hint source, the sweep and the report."""

from __future__ import annotations

import csv
import json
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest

from rl_trainer.core.local_server import local_hint_server
from rl_trainer.reporting.report import report
from rl_trainer.running.run import run_one, train
from rl_trainer.running.sweep import SweepConfigError, load_runs, sweep
from rl_trainer.train import TrainArgs

pytestmark = pytest.mark.slow


def short(tmp_path: Path, **changes: object) -> TrainArgs:
    args = TrainArgs(frames=512, n_envs=4, out=tmp_path, progress=False, plot=False)
    return replace(args, **changes)  # type: ignore[arg-type]


def first_episodes(run_dir: Path, n: int = 8) -> list[dict[str, str]]:
    with (run_dir / "episodes.csv").open() as f:
        return list(csv.DictReader(f))[:n]


@pytest.mark.parametrize("algo", ["ppo", "a2c", "dqn", "reinforce"])
def test_each_algorithm_trains_with_oracle_hints(tmp_path: Path, algo: str) -> None:
    [result] = train(short(tmp_path, algo=algo, hints="oracle", hint_every=2, plot=True))
    run = result.run_dir
    assert json.loads((run / "config.json").read_text())["algo"] == algo
    assert result.summary["episodes"] == len(first_episodes(run, 10_000)) > 0
    assert result.summary["hint_available"] == pytest.approx(0.5, abs=0.1)
    assert (run / "learning_curve.png").stat().st_size > 0
    assert any((run / "tb").rglob("events.out.tfevents.*"))


@pytest.fixture(scope="module")
def mock_server() -> Iterator[str]:
    with local_hint_server(["--backend", "mock"]) as url:
        yield url


@pytest.mark.parametrize("hints", ["none", "oracle", "random", "noisy", "llm"])
@pytest.mark.parametrize("algo", ["ppo", "a2c", "dqn", "reinforce"])
def test_every_algorithm_trains_with_every_hint_source(
    tmp_path: Path, mock_server: str, algo: str, hints: str
) -> None:
    args = short(tmp_path, algo=algo, hints=hints)
    result = run_one(args, 0, mock_server if hints == "llm" else None)
    assert result.summary["episodes"] > 0
    if hints == "none":
        assert result.summary["hint_available"] is None
    else:
        assert result.summary["hint_available"] == pytest.approx(1.0)


@pytest.mark.parametrize("algo", ["ppo", "reinforce"])
def test_the_text_variant_trains_with_the_mission_in_the_observation(
    tmp_path: Path, algo: str
) -> None:
    [result] = train(short(tmp_path, algo=algo, hints="oracle", mission_tokens=True))
    assert result.summary["method"] == "oracle f=1 +text"
    assert result.summary["episodes"] > 0


def test_llm_hints_come_from_a_local_server_started_and_stopped_for_the_run(
    tmp_path: Path,
) -> None:
    [result] = train(short(tmp_path, hints="llm", backend="mock", hint_every=2))
    client = result.summary["client"]
    assert client["calls"] > 0
    assert client["failures"] == {}
    assert result.summary["hint_available"] == pytest.approx(0.5, abs=0.1)


def test_a_dead_server_costs_hints_not_the_run(tmp_path: Path) -> None:
    from tests.helpers import free_port

    args = short(tmp_path, hints="llm", server=f"http://127.0.0.1:{free_port()}", deadline_ms=200)
    [result] = train(args)
    assert result.summary["episodes"] > 0
    assert result.summary["hint_available"] == 0.0
    assert result.summary["client"]["fallbacks"]["unreachable"] > 0


@pytest.mark.parametrize("hints", ["none", "oracle"])
def test_the_same_seed_gives_the_same_first_episodes(tmp_path: Path, hints: str) -> None:
    [a] = train(short(tmp_path / "a", hints=hints, seeds=(3,)))
    [b] = train(short(tmp_path / "b", hints=hints, seeds=(3,)))
    [c] = train(short(tmp_path / "c", hints=hints, seeds=(4,)))
    assert first_episodes(a.run_dir) == first_episodes(b.run_dir)
    assert first_episodes(a.run_dir) != first_episodes(c.run_dir)


def test_a_sweep_runs_its_grid_once_and_the_report_tabulates_it(tmp_path: Path) -> None:
    config = tmp_path / "sweep.yaml"
    config.write_text(
        f"out: {tmp_path / 'runs'}\nframes: 512\nn_envs: 4\nprocesses: 2\nseeds: [0, 1]\n"
        "envs: [BabyAI-GoToObj-v0]\n"
        "methods:\n  - {hints: none}\n  - {hints: oracle, hint_every: 5}\n"
    )
    runs = sweep(config)
    assert len(runs) == 4
    assert all((r / "summary.json").exists() for r in runs)
    stamps = [(r / "summary.json").stat().st_mtime_ns for r in runs]
    assert sweep(config) == runs  # resumable: nothing runs twice
    assert [(r / "summary.json").stat().st_mtime_ns for r in runs] == stamps

    text = report(tmp_path / "runs")
    assert "| BabyAI-GoToObj-v0 | ppo | baseline | – | 2 |" in text
    assert "| BabyAI-GoToObj-v0 | ppo | oracle f=5 | observation | 2 |" in text
    assert "frames to 90%" in text
    assert (tmp_path / "runs" / "BabyAI-GoToObj-v0_curves.png").stat().st_size > 0
    assert (tmp_path / "runs" / "BabyAI-GoToObj-v0_frames.png").stat().st_size > 0


def test_a_sweep_config_with_an_unknown_setting_is_refused(tmp_path: Path) -> None:
    config = tmp_path / "bad.yaml"
    config.write_text("frames: 512\nmethods:\n  - {hints: oracle, hint_evry: 5}\n")
    with pytest.raises(SweepConfigError, match="hint_evry"):
        load_runs(config)


CONFIGS = sorted((Path(__file__).parents[2] / "configs").glob("*.yaml"))


@pytest.mark.parametrize("config", CONFIGS, ids=lambda p: p.stem)
def test_the_shipped_sweep_configs_load(config: Path) -> None:
    runs, processes = load_runs(config)
    assert runs
    assert processes >= 1
