"""A run's own hint server answers one batch of the run's shape before training starts, and
the deadline follows from that batch's latency."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import httpx
import numpy as np
import pytest

from rl_trainer.core.local_server import local_hint_server
from rl_trainer.core.warm_up import choose_deadline_ms, warm_up
from rl_trainer.running.parts import make_vec_env
from rl_trainer.running.run import train
from rl_trainer.running.server import warm_up_requests
from rl_trainer.train import TrainArgs

pytestmark = pytest.mark.slow


def short(tmp_path: Path, **changes: object) -> TrainArgs:
    args = TrainArgs(frames=256, n_envs=4, out=tmp_path, progress=False, plot=False)
    return replace(args, hints="llm", backend="mock", **changes)  # type: ignore[arg-type]


def test_the_deadline_is_three_warm_up_latencies_within_its_bounds() -> None:
    assert choose_deadline_ms(0.05) == 2500  # a fast server: the floor
    assert choose_deadline_ms(1.3) == 3900
    assert choose_deadline_ms(3.1) == 9300  # 8 hints on a busy 2-core machine
    assert choose_deadline_ms(20.0) == 30_000  # capped


def test_the_warm_up_batch_is_the_runs_first_states_with_its_prompt_options(
    tmp_path: Path,
) -> None:
    args = short(tmp_path, encoding="natural", seeds=(5,))
    requests = warm_up_requests(args)
    venv = make_vec_env(args, 5, oracle=False)
    first = venv.reset()
    venv.close()
    assert len(requests) == 4
    for i, request in enumerate(requests):
        assert request["options"] == {"encoding": "natural"}
        assert request["deadline_ms"] == 60_000  # it waits for the model, however slow
        assert np.array_equal(request["state"]["image"], first["image"][i])
        assert request["goal"]


def test_a_slow_server_gets_a_longer_deadline_and_the_run_says_why(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("HINT_MOCK_LATENCY_MS", "1200")  # the local server inherits it
    # One short rollout with few calls: every call after the warm-up waits 1.2 s too.
    [result] = train(short(tmp_path, frames=64, ppo_steps=16, hint_every=8))
    warm = result.warm_up
    assert warm is not None
    assert not warm.given
    assert warm.hints == 4
    assert 1.2 <= warm.latency_s < 3.0
    assert warm.deadline_ms == choose_deadline_ms(warm.latency_s) >= 3600
    config = json.loads((result.run_dir / "config.json").read_text())
    assert config["deadline_ms"] == warm.deadline_ms  # the run used it
    said = capsys.readouterr().err
    assert f"warm-up batch of 4 hints took {warm.latency_s:.2f} s" in said
    assert f"deadline {warm.deadline_ms:,} ms: 3x that" in said


def test_a_deadline_given_is_kept_after_the_warm_up(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    [result] = train(short(tmp_path, deadline_ms=7000))
    assert result.warm_up is not None
    assert result.warm_up.given
    assert json.loads((result.run_dir / "config.json").read_text())["deadline_ms"] == 7000
    assert "the deadline is 7,000 ms, as --deadline-ms says" in capsys.readouterr().err


def test_the_warm_up_fills_the_servers_cache_with_the_runs_first_states(tmp_path: Path) -> None:
    requests = warm_up_requests(short(tmp_path))
    with local_hint_server(["--backend", "mock"]) as url:
        assert warm_up(url, requests) > 0
        again = httpx.post(f"{url}/v1/hints", json={"requests": requests}).json()["hints"]
    assert {h["source"] for h in again} == {"cache"}
