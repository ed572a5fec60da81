"""The hint quality a run saw: shown hints against the oracle, beside the best constant."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from hintrl_schemas.domains.minigrid import ACTIONS
from rl_trainer.core.hint_quality import HintQuality
from rl_trainer.core.hint_sources import OracleHints
from rl_trainer.core.local_server import local_hint_server
from rl_trainer.core.wrappers import HintObservation
from rl_trainer.running.run import run_one
from rl_trainer.train import TrainArgs
from tests.trainer.test_wrapper import Recorder, step
from tests.trainer.toy_env import ToyGrid

LEFT, FORWARD = ACTIONS.index("left"), ACTIONS.index("forward")


def test_the_match_rate_stands_beside_the_oracles_most_common_action() -> None:
    quality = HintQuality()
    for hint, oracle in [(2, 2), (2, 2), (0, 2), (0, 0), (1, 1)]:
        quality.add(hint, oracle)
    assert quality.summary(ACTIONS) == {
        "shown": 5,
        "matched_oracle": 0.8,
        "best_constant": {"action": "forward", "share": 0.6},
    }


def test_ties_for_the_best_constant_go_to_the_lowest_action() -> None:
    quality = HintQuality()
    quality.add(0, 2)
    quality.add(0, 1)
    summary = quality.summary(ACTIONS)
    assert summary is not None
    assert summary["best_constant"] == {"action": "right", "share": 0.5}
    assert HintQuality().summary(ACTIONS) is None


def test_the_wrapper_compares_each_shown_hint_once_with_the_oracle_of_its_state() -> None:
    # ToyGrid's oracle always says forward; Recorder always hints left.
    venvs = [DummyVecEnv([lambda: ToyGrid(4)] * 2) for _ in range(2)]
    wrong = HintObservation(venvs[0], Recorder(), hint_every=2)
    right = HintObservation(venvs[1], OracleHints(ACTIONS), hint_every=2)
    for venv in (wrong, right):
        venv.reset()
        for _ in range(7):
            step(venv)
    # Steps 0 and 2 of each 4-step episode are due: 2 episodes × 2 envs × 2 hints.
    assert wrong.quality.summary(ACTIONS) == {
        "shown": 8,
        "matched_oracle": 0.0,
        "best_constant": {"action": "forward", "share": 1.0},
    }
    right_summary = right.quality.summary(ACTIONS)
    assert right_summary is not None
    assert right_summary["matched_oracle"] == 1.0


@pytest.mark.slow
def test_rule_hints_match_the_bot_far_more_often_than_random_ones(tmp_path: Path) -> None:
    args = TrainArgs(frames=1024, n_envs=4, out=tmp_path, progress=False, plot=False)
    args = replace(args, hint_quality_sample=1.0)  # every hint, so that 1024 frames do
    with local_hint_server(["--backend", "mock"]) as url:
        mock = run_one(replace(args, hints="llm"), 0, url).summary["hint_quality"]
    random = run_one(replace(args, hints="random"), 0, None).summary["hint_quality"]
    print(f"mock {mock}, random {random}")
    assert mock["shown"] > 500
    assert random["shown"] > 500
    # Uniform over 7 actions matches about 1 in 7; the mock's rules follow the bot's plan.
    assert random["matched_oracle"] == pytest.approx(1 / 7, abs=0.06)
    assert mock["matched_oracle"] > random["matched_oracle"] + 0.25
    for quality in (mock, random):
        assert quality["best_constant"]["action"] in ACTIONS
        assert 1 / 7 <= quality["best_constant"]["share"] <= 1


@pytest.mark.slow
def test_by_default_llm_and_random_hints_are_compared_in_a_tenth_of_the_episodes(
    tmp_path: Path,
) -> None:
    args = TrainArgs(frames=4096, n_envs=4, out=tmp_path, progress=False, plot=False)
    summary = run_one(replace(args, hints="random"), 0, None).summary
    shown = summary["ledger"]["answers"]["local"]
    assert 0.03 * shown <= summary["hint_quality"]["shown"] <= 0.25 * shown
    oracle = run_one(replace(args, hints="oracle"), 0, None).summary
    assert oracle["hint_quality"]["shown"] == oracle["ledger"]["answers"]["local"]


@pytest.mark.slow
def test_no_oracle_is_computed_when_hint_quality_is_off(tmp_path: Path) -> None:
    args = TrainArgs(frames=256, n_envs=2, out=tmp_path, progress=False, plot=False)
    summary = run_one(replace(args, hints="random", hint_quality=False), 0, None).summary
    assert "hint_quality" not in summary
    assert summary["hint_available"] == pytest.approx(1.0)
