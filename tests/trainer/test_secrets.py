"""A run's secrets never reach a file: not its config.json, summary.json, checkpoints, logs
or plot, nor its local hint server's log."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest

from rl_trainer.cli import run
from rl_trainer.running import checkpoints
from rl_trainer.train import TrainArgs

KEY = "sk-test-0123456789abcdef"


def files_under(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*") if p.is_file())


@pytest.mark.usefixtures("one_torch_thread")
def test_no_file_a_run_writes_holds_its_api_key(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # The local server the run starts asks for the key (it inherits the environment), and
    # writes its log under the test's folder, so that the scan covers it too.
    monkeypatch.setenv("HINT_API_KEY", KEY)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    # A finished run clears its checkpoints: kept here, so that they are scanned.
    monkeypatch.setattr(checkpoints, "clear", lambda folder: None)
    args = TrainArgs(
        hints="llm",
        backend="mock",
        api_key=KEY,
        frames=512,
        n_envs=2,
        ppo_steps=64,
        checkpoint_every=128,
        eval_episodes=0,
        torch_threads=1,
        out=tmp_path / "runs",
        progress=False,
    )
    run(args)
    written = files_under(tmp_path)
    names = {p.name for p in written}
    assert {"config.json", "summary.json", "episodes.csv", "learning_curve.png"} <= names
    assert any(p.suffix == ".ckpt" for p in written)
    assert any(p.name.startswith("hint-server-") for p in written)  # the server's log
    assert any(p.name.startswith("events.out.tfevents") for p in written)
    holding = [str(p.relative_to(tmp_path)) for p in written if KEY.encode() in p.read_bytes()]
    assert holding == []
