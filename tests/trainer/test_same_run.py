"""One notion of "the same run" for ``train --resume`` and a sweep's skip: the whole config
but the settings that change only how a run is run or reported. Results of other settings
are refused, with the settings named, and never deleted or truncated."""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from rl_trainer.cli import main
from rl_trainer.running import checkpoints
from rl_trainer.running.run import run_one
from rl_trainer.running.settings import run_config, run_dir_for
from rl_trainer.running.sweep import SweepFailed, conflict, finished, load_runs, sweep
from rl_trainer.train import TrainArgs

TINY = ("--domain", "tictactoe", "--frames", "256", "--n-envs", "2", "--no-plot")


def tiny(out: Path) -> TrainArgs:
    return TrainArgs(domain="tictactoe", frames=256, n_envs=2, out=out, progress=False, plot=False)


def contents(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def refused(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    """``rl-trainer train ARGV``: exit status 2 and the one line it printed."""
    monkeypatch.setattr(sys, "argv", ["rl-trainer", "train", *argv])
    with pytest.raises(SystemExit) as exit_:
        main()
    assert exit_.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines[-1].startswith("rl-trainer: error: "), lines
    return lines[-1]


@pytest.mark.usefixtures("one_torch_thread")
def test_resuming_a_finished_run_with_a_mistyped_flag_is_refused_and_keeps_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    run = run_one(tiny(tmp_path), 0, None).run_dir
    before = contents(run)
    line = refused(
        monkeypatch, capsys, *TINY, "--out", str(tmp_path), "--learning-rate", "0.001", "--resume"
    )
    assert "other settings (learning_rate None, now 0.001)" in line
    assert contents(run) == before  # summary.json and episodes.csv as they were
    # The settings that change only how it runs or reports do not make another run.
    again = run_one(
        replace(tiny(tmp_path), resume=True, torch_threads=1, metrics_window=7), 0, None
    )
    assert again.summary == json.loads(before["summary.json"])
    assert contents(run) == before


def test_an_older_summary_without_settings_is_never_overwritten(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    run = run_dir_for(tiny(tmp_path), 0)
    run.mkdir(parents=True)
    (run / "summary.json").write_text(json.dumps({"frames": 128, "final_success": 0.5}))
    (run / "episodes.csv").write_text("frames\n1\n")
    before = contents(run)
    line = refused(monkeypatch, capsys, *TINY, "--out", str(tmp_path), "--resume")
    assert "records no settings (an older run's) and is of 128 frames, not 256" in line
    assert contents(run) == before
    assert not finished(tiny(tmp_path), 0)
    assert conflict(replace(tiny(tmp_path), resume=True), 0) is not None
    # Of the same budget it is taken as this run's, since nothing else can be told.
    (run / "summary.json").write_text(json.dumps({"frames": 256, "final_success": 0.5}))
    assert run_one(replace(tiny(tmp_path), resume=True), 0, None).summary["final_success"] == 0.5
    assert finished(tiny(tmp_path), 0)


def test_a_checkpoint_of_other_settings_is_refused_and_stays(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    args = tiny(tmp_path)
    run = run_dir_for(args, 0)
    config = run_config(args, 0) | {"ent_coef": 0.05}
    saved = checkpoints.Checkpoint(frames=128, episodes=0, model=b"", config=config)
    checkpoints.save(run / checkpoints.FOLDER, saved)
    before = contents(run)
    line = refused(monkeypatch, capsys, *TINY, "--out", str(tmp_path), "--resume")
    assert ".ckpt is of other settings (ent_coef 0.05, now 0.01)" in line
    assert contents(run) == before  # not set aside


def test_a_sweep_does_not_count_an_edited_method_as_done(tmp_path: Path) -> None:
    grid = tmp_path / "grid.yaml"
    settings = f"domain: tictactoe\nframes: 256\nn_envs: 2\nplot: false\nout: {tmp_path}\n"
    grid.write_text(settings + "methods:\n  - {name: mine, hints: none}\n")
    [(args, seed)], _ = load_runs(grid)
    run = run_one(replace(args, progress=False), seed, None).run_dir
    assert finished(args, seed)
    before = contents(run)
    grid.write_text(settings + "methods:\n  - {name: mine, hints: none, ent_coef: 0.05}\n")
    [(edited, _)], _ = load_runs(grid)
    assert run_dir_for(edited, seed) == run  # the same folder
    assert not finished(edited, seed)
    with pytest.raises(SweepFailed, match=r"ent_coef 0\.01, now 0\.05"):
        sweep(grid)
    assert contents(run) == before


@pytest.mark.usefixtures("one_torch_thread")
def test_a_finished_run_without_its_states_is_kept_and_says_it_has_none(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from rl_trainer.running.settings import finished_run

    run = run_one(tiny(tmp_path), 0, None).run_dir
    before = contents(run)
    asked = replace(tiny(tmp_path), save_states=10)
    summary, note = finished_run(run, run_config(asked, 0))
    assert summary is not None  # the same run: the sample changes nothing it learnt
    assert "no states.jsonl: it finished before --save-states" in note
    assert finished_run(run, run_config(tiny(tmp_path), 0))[1] == ""  # none asked: no word
    again = run_one(replace(asked, resume=True), 0, None)
    assert "no states.jsonl" in capsys.readouterr().err
    assert again.summary == json.loads(before["summary.json"])
    assert contents(run) == before
