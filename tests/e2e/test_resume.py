"""A real run killed with SIGKILL mid-way, then ``rl-trainer train --resume``: it goes on from
its last checkpoint, having lost fewer than ``--checkpoint-every`` frames, with no episode
counted twice and a whole summary; and a sweep resumes a half-finished run the same way."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from rl_trainer.running import checkpoints
from rl_trainer.running.runlog import Episode, read_episodes

pytestmark = pytest.mark.slow

FRAMES = 12_000
EVERY = 2_000
N_ENVS = 4


@dataclass(frozen=True)
class Case:
    settings: tuple[str, ...]
    step: int
    """Frames between two of the algorithm's boundaries (the budget is rounded up to it)."""
    hinted: bool = False


CASES = {
    "ppo": Case(
        ("--env", "BabyAI-GoToObj-v0", "--algo", "ppo", "--hints", "oracle", "--hint-every", "2"),
        step=128 * N_ENVS,
        hinted=True,
    ),
    "maskable-ppo": Case(
        ("--domain", "tictactoe", "--algo", "ppo", "--hints", "random"), 128 * N_ENVS, True
    ),
    "masked-dqn": Case(("--domain", "tictactoe", "--algo", "dqn"), step=N_ENVS),
    "sb3-dqn": Case(("--env", "BabyAI-GoToObj-v0", "--algo", "dqn"), step=4 * N_ENVS),
    "reinforce": Case(("--env", "BabyAI-GoToObj-v0", "--algo", "reinforce"), 128 * N_ENVS),
}


def command(out: Path, case: Case, *extra: str) -> list[str]:
    return [
        *(sys.executable, "-m", "rl_trainer.cli", "train", *case.settings),
        *("--frames", str(FRAMES), "--n-envs", str(N_ENVS), "--checkpoint-every", str(EVERY)),
        *("--eval-episodes", "8", "--out", str(out), "--no-progress", "--no-plot", "--json"),
        *extra,
    ]


def whole_rows(path: Path) -> list[Episode]:
    """The episodes of a killed run's log (a row cut off by the kill left out)."""
    text = path.read_bytes()
    cut = path.parents[3] / "killed-episodes.csv"  # beside the runs, not in one
    cut.write_bytes(text[: text.rfind(b"\n") + 1])
    return read_episodes(cut)


def run_folder(out: Path) -> Path:
    [folder] = out.glob("*/*/seed0")
    return folder


def kill_after_a_checkpoint(out: Path, case: Case) -> Path:
    """Starts the run and kills it with SIGKILL once a checkpoint exists and the run has
    logged an episode after it (so that resuming must drop some); returns its folder."""
    process = subprocess.Popen(command(out, case), stdout=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 300
        while True:
            assert process.poll() is None, "the run ended before it could be killed"
            assert time.monotonic() < deadline, "no checkpoint in time"
            folders = list(out.glob("*/*/seed0"))
            newest = checkpoints.latest(folders[0] / checkpoints.FOLDER) if folders else None
            if newest is not None:
                frames = int(newest.stem.removeprefix("frame-"))
                if any(e.frames > frames for e in whole_rows(folders[0] / "episodes.csv")):
                    break
            time.sleep(0.02)  # polling for the run's progress, not for a result
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait()
    return run_folder(out)


@pytest.mark.parametrize("name", list(CASES))
def test_a_killed_run_resumes_from_its_last_checkpoint(tmp_path: Path, name: str) -> None:
    case = CASES[name]
    run = kill_after_a_checkpoint(tmp_path, case)
    assert not (run / "summary.json").exists()
    found = checkpoints.newest_loadable(run / checkpoints.FOLDER)
    assert found is not None
    checkpoint, _ = found
    before = whole_rows(run / "episodes.csv")
    assert before[-1].frames > checkpoint.frames  # episodes the resumed run must drop
    assert before[-1].frames - checkpoint.frames <= EVERY  # the work lost: at most N frames

    done = subprocess.run(
        command(tmp_path, case, "--resume"), capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert f"resuming from {run / checkpoints.FOLDER}" in done.stderr
    summary = json.loads((run / "summary.json").read_text())
    assert summary["resumed_from"] == [checkpoint.frames]

    rows = read_episodes(run / "episodes.csv")
    frames = [e.frames for e in rows]
    assert frames == sorted(frames)  # no frame counted twice: the dropped rows are gone
    assert rows[: checkpoint.episodes] == before[: checkpoint.episodes]
    assert all(e.frames > checkpoint.frames for e in rows[checkpoint.episodes :])
    total = math.ceil(FRAMES / case.step) * case.step  # an uninterrupted run's frames
    assert FRAMES - 1_000 < frames[-1] <= total
    assert summary["episodes"] == len(rows)
    assert summary["frames"] == FRAMES
    if case.hinted:  # the hint counters went on from the checkpoint's, not from 0
        asked = summary["schedule"]["asked"]
        assert asked > checkpoint.parts["hints"]["schedule"]["asked"]
        assert summary["ledger"]["hints"] == asked
        assert summary["hint_available"] is not None
    if "evaluation" in summary:
        assert summary["evaluation"]["frames"][-1] == total
    tb_runs = list((run / "tb").iterdir())
    assert len(tb_runs) == 1  # TensorBoard went on in the killed run's folder
    assert len(checkpoints.all_checkpoints(run / checkpoints.FOLDER)) <= checkpoints.KEEP


def test_the_oracle_hint_counts_cover_the_whole_run(tmp_path: Path) -> None:
    """Oracle hints every second step: a hint for about half the frames, counted over the
    killed run's frames and the resumed run's (were the counts restarted at the resume,
    they would cover only the frames after the checkpoint)."""
    case = CASES["ppo"]
    run = kill_after_a_checkpoint(tmp_path, case)
    found = checkpoints.newest_loadable(run / checkpoints.FOLDER)
    assert found is not None
    resumed_at = found[0].frames
    subprocess.run(command(tmp_path, case, "--resume"), check=True, capture_output=True)
    summary: dict[str, Any] = json.loads((run / "summary.json").read_text())
    total = math.ceil(FRAMES / case.step) * case.step
    asked = summary["schedule"]["asked"]
    assert asked > 0.45 * total > 0.5 * (total - resumed_at)
    assert summary["hint_quality"]["shown"] == asked  # every oracle hint is compared


def test_a_sweep_resumes_a_half_finished_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from rl_trainer.running.run import run_one
    from rl_trainer.running.sweep import load_runs, sweep

    config = tmp_path / "sweep.yaml"
    config.write_text(
        "domain: tictactoe\nalgo: dqn\nframes: 4000\nn_envs: 4\ncheckpoint_every: 1000\n"
        f"plot: false\ntorch_threads: 1\nout: {tmp_path / 'runs'}\nseeds: [0]\n"
    )
    [(args, seed)], _ = load_runs(config)
    assert args.resume  # a sweep resumes by default

    class Stopped(Exception):
        pass

    save = checkpoints.RunCheckpoints.save

    def save_then_stop(self: checkpoints.RunCheckpoints, model: Any) -> Path:
        save(self, model)
        raise Stopped  # the sweep's machine went down after its first checkpoint

    monkeypatch.setattr(checkpoints.RunCheckpoints, "save", save_then_stop)
    with pytest.raises(Stopped):
        run_one(args, seed, None)
    monkeypatch.undo()
    run = run_folder(tmp_path / "runs")
    stopped_at = checkpoints.latest(run / checkpoints.FOLDER)
    assert stopped_at is not None
    assert not (run / "summary.json").exists()

    sweep(config)  # its run process is a new one, without the patch
    summary = json.loads((run / "summary.json").read_text())
    assert summary["resumed_from"] == [int(stopped_at.stem.removeprefix("frame-"))]
    frames = [e.frames for e in read_episodes(run / "episodes.csv")]
    assert frames == sorted(frames)
