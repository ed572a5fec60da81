"""Each trainer process takes its share of the cores for torch, not all of them."""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest

from rl_trainer.core.local_server import local_server_args
from rl_trainer.running import threads
from rl_trainer.running.run import run_one, train
from rl_trainer.running.sweep import sweep
from rl_trainer.train import TrainArgs

CORES = threads.available_cores()


def test_a_share_is_the_cores_divided_among_the_processes_and_at_least_one() -> None:
    assert threads.share(1) == CORES
    assert threads.share(2) == max(1, CORES // 2)
    assert threads.share(CORES * 4) == 1
    assert threads.share(0) == CORES


def test_a_local_server_is_told_its_share_only_when_there_is_one() -> None:
    assert local_server_args("mock", 3) == ["--backend", "mock", "--torch-threads", "3"]
    assert local_server_args(None) == []
    assert local_server_args(None, adapter=Path("models/a")) == ["--adapter", "models/a"]


@pytest.fixture
def restore_threads() -> Iterator[None]:
    before = threads.current()
    yield
    threads.use_threads(before)


@pytest.mark.slow
@pytest.mark.usefixtures("restore_threads")
def test_a_run_uses_the_threads_it_is_given(tmp_path: Path) -> None:
    args = TrainArgs(frames=256, n_envs=2, out=tmp_path, progress=False, plot=False)
    summary = run_one(replace(args, torch_threads=1), 0, None).summary
    assert summary["torch_threads"] == 1


@pytest.mark.slow
@pytest.mark.usefixtures("restore_threads")
def test_a_run_of_its_own_takes_one_thread_so_that_trainers_side_by_side_share_the_cores(
    tmp_path: Path,
) -> None:
    args = TrainArgs(frames=256, n_envs=2, out=tmp_path, progress=False, plot=False)
    [result] = train(args)
    assert result.summary["torch_threads"] == threads.STANDALONE == 1


@pytest.mark.slow
@pytest.mark.skipif(CORES < 2, reason="one core: every share is the whole machine")
def test_each_process_of_a_sweep_takes_its_share_of_the_cores(tmp_path: Path) -> None:
    config = tmp_path / "sweep.yaml"
    config.write_text(
        f"out: {tmp_path / 'runs'}\nframes: 256\nn_envs: 2\nprocesses: 2\nseeds: [0, 1]\n"
        "methods:\n  - {hints: none}\n"
    )
    runs = sweep(config)
    used = [json.loads((run / "summary.json").read_text())["torch_threads"] for run in runs]
    assert used == [CORES // 2] * 2
