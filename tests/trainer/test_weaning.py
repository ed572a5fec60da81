"""Hints that teach: the evaluation at matched frames (rl_trainer.algos.evaluation) and the
ways to wean an agent off its hints (withdrawal in rl_trainer.core.schedule, distillation in
rl_trainer.algos.hint_use)."""

from __future__ import annotations

import doctest
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.torch_layers import CombinedExtractor
from stable_baselines3.common.vec_env import DummyVecEnv

import rl_trainer.algos.evaluation
from rl_trainer.algos.evaluation import (
    EVAL_SEED_BASE,
    PolicyEvaluation,
    WithheldHints,
    eval_seeds,
    seeded_factories,
)
from rl_trainer.algos.hint_use import KickstartSchedule, kickstart_class
from rl_trainer.core.schedule import HintSchedule, ScheduleConfig, parse_withdraw
from rl_trainer.domains.base import OneHotHints
from tests.trainer.test_hint_use import HintedToy, K

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_docstring_examples() -> None:
    assert doctest.testmod(rl_trainer.algos.evaluation).failed == 0


class ResetLog(gym.Wrapper[Any, Any, Any, Any]):
    """Records the seed of every reset that reaches the env."""

    def __init__(self, env: gym.Env[Any, Any], log: list[int | None]) -> None:
        super().__init__(env)
        self.log = log

    def reset(self, **kwargs: Any) -> Any:
        self.log.append(kwargs.get("seed"))
        return self.env.reset(**kwargs)


def played_seeds(episodes: int) -> list[int | None]:
    log: list[int | None] = []
    venv = DummyVecEnv(seeded_factories(lambda: ResetLog(HintedToy(), log), episodes))
    venv.reset()
    for _ in range(10 * episodes):  # ten-step episodes: every env plays its share and more
        venv.step(np.zeros(venv.num_envs, dtype=np.int64))
    return log


@pytest.mark.parametrize("episodes", [5, 32])
def test_the_evaluation_plays_the_same_held_out_levels_whatever_the_run(episodes: int) -> None:
    first, again = played_seeds(episodes), played_seeds(episodes)
    assert first == again  # every run, every point: the same levels
    assert all(isinstance(s, int) for s in first)
    # every one of the episodes' seeds was played, and none of them below the base
    assert set(range(EVAL_SEED_BASE, EVAL_SEED_BASE + episodes)) <= set(first)
    assert min(s for s in first if s is not None) == EVAL_SEED_BASE
    # training seeds its envs from the run's seed upwards (venv.seed(seed)): disjoint
    for run_seed in (0, 1, 2, 99):
        training = set(range(run_seed, run_seed + 64))
        assert not training & set(first)
    assert sorted(s for row in eval_seeds(episodes) for s in row) == list(
        range(EVAL_SEED_BASE, EVAL_SEED_BASE + episodes)
    )


class Recording:
    """A policy that plays action 0 and keeps every observation it was shown."""

    def __init__(self) -> None:
        self.seen: list[dict[str, np.ndarray]] = []
        self.logger = type("NoLog", (), {"record": lambda *a, **k: None})()

    def predict(self, obs: dict[str, np.ndarray], **_: Any) -> tuple[np.ndarray, None]:
        self.seen.append({k: np.array(v) for k, v in obs.items()})
        return np.zeros(len(obs["x"]), dtype=np.int64), None


def test_the_withheld_view_shows_no_hint_at_any_step() -> None:
    encoder = OneHotHints(["a"] * K)

    def withheld() -> Any:
        return WithheldHints(DummyVecEnv(seeded_factories(HintedToy, 12)), encoder)

    evaluation = PolicyEvaluation({"withheld": withheld}, every=100, episodes=12)
    policy = Recording()
    evaluation.model = policy  # type: ignore[assignment]
    evaluation.num_timesteps = 100
    evaluation.evaluate(final=True)
    assert len(policy.seen) >= 10  # the episodes were played
    assert all(not obs["hint_available"].any() for obs in policy.seen)
    assert all(not obs["hint"].any() for obs in policy.seen)
    summary = evaluation.summary()
    assert summary["frames"] == [100]
    assert summary["withheld"]["sampling"] == [1.0]  # action 0 wins the toy
    assert summary["withheld"]["greedy"] == [1.0]


def test_withdrawal_gives_due_hints_with_the_chance_its_schedule_says() -> None:
    config = ScheduleConfig(withdraw=parse_withdraw("0.2:0.6"))
    plan = HintSchedule(config, n_actions=K, seed=0)
    steps = np.zeros(10, dtype=np.int64)  # every env due at every step
    for progress, expected in [(0.0, 1.0), (0.2, 1.0), (0.3, 0.75), (0.4, 0.5), (0.5, 0.25)]:
        plan.progress = progress
        asked = sum(len(plan.due(steps, dict)) for _ in range(400))
        assert asked / 4000 == pytest.approx(expected, abs=0.03), progress
    plan.progress = 0.6
    assert all(not plan.due(steps, dict) for _ in range(100))  # after B: no hints at all
    assert plan.skipped["withdrawn"] > 0
    assert plan.summary()["withdraw"] == [0.2, 0.6]


@pytest.mark.parametrize("text", ["0.6:0.2", "1.5:2", "half", "0.1:0.2:0.3"])
def test_an_impossible_withdrawal_is_refused(text: str) -> None:
    with pytest.raises(ValueError, match="withdraw"):
        ScheduleConfig(withdraw=parse_withdraw(text))


def test_a_kickstart_schedule_falls_to_its_floor_and_stays() -> None:
    s = KickstartSchedule(weight=4.0, decay=0.5, floor=0.5)
    assert [s.at(p) for p in (0.0, 0.25, 0.5, 1.0)] == [4.0, 2.25, 0.5, 0.5]


def trained_parameters(teacher: str | None, weight: float) -> list[torch.Tensor]:
    """A PPO on the hinted toy after two updates: plain, or kickstarted by ``teacher``."""
    venv = DummyVecEnv([HintedToy, HintedToy])
    kwargs: dict[str, Any] = {"policy_kwargs": {"features_extractor_class": CombinedExtractor}}
    algo: type[Any] = PPO
    if teacher is not None:
        algo = kickstart_class(PPO)
        kwargs |= {
            "kickstart": KickstartSchedule(weight=weight, decay=1.0),
            "n_hint_actions": K,
            "teacher": teacher,
        }
    model = algo("MultiInputPolicy", venv, n_steps=32, batch_size=32, seed=0, **kwargs)
    model.learn(128)
    return [p.detach().clone() for p in model.policy.parameters()]


@pytest.mark.parametrize("teacher", ["hint", "self"])
def test_distillation_leaves_the_policy_as_it_was_where_its_weight_is_zero(teacher: str) -> None:
    plain = trained_parameters(None, 0.0)
    unweighted = trained_parameters(teacher, 0.0)
    assert all(torch.equal(a, b) for a, b in zip(plain, unweighted, strict=True))
    # and the test can fail: with a weight, the same run moves the policy elsewhere
    weighted = trained_parameters(teacher, 1.0)
    assert not all(torch.equal(a, b) for a, b in zip(plain, weighted, strict=True))


def evaluated_summary(source: str, withheld: float, hinted: float | None = None) -> dict[str, Any]:
    evaluation: dict[str, Any] = {
        "frames": [500, 1000],
        "withheld": {
            "sampling": [withheld / 2, withheld],
            "greedy": [None, withheld / 2],
            "frames_to": {"50": 750.0 if withheld >= 0.5 else None},
        },
    }
    if hinted is not None:
        evaluation["hinted"] = {"sampling": [hinted, hinted], "greedy": [None, hinted]}
    return {"config": {"hints": source}, "evaluation": evaluation}


def test_the_matched_frames_table_sets_each_method_beside_its_baseline() -> None:
    from rl_trainer.reporting.evaluation_report import evaluation_table
    from rl_trainer.reporting.report import Group

    def group(method: str, summaries: list[dict[str, Any]]) -> Group:
        return Group("Env", "ppo", method, (Path("x"),) * len(summaries), tuple(summaries))

    table = evaluation_table(
        [
            group("random", [evaluated_summary("random", 0.2, 0.3)] * 2),
            group("baseline", [evaluated_summary("none", 0.2), evaluated_summary("none", 0.3)]),
            group("oracle", [evaluated_summary("oracle", 0.9, 1.0)] * 2),
        ]
    )
    rows = table.splitlines()[2:]
    assert rows[0].startswith("| Env | baseline |")  # the baseline first, then the methods
    assert "| oracle |" in rows[1]
    assert "+65.0 *" in rows[1]  # 90 against 25: beyond both spreads
    assert "90.0 ± 0.0 | 45.0 ± 0.0 | 100.0 ± 0.0 | 750 ± 0" in rows[1]
    assert "random (control)" in rows[2]
    assert "| -5.0 |" in rows[2]  # within the spread: no star


def test_the_gap_to_the_baseline_is_on_the_seeds_both_ran() -> None:
    from rl_trainer.reporting.evaluation_report import evaluation_table
    from rl_trainer.reporting.groups import Group

    def seeded(summary: dict[str, Any], seed: int) -> dict[str, Any]:
        return summary | {"seed": seed}

    baseline = [seeded(evaluated_summary("none", w), i) for i, w in enumerate((0.2, 0.3, 0.7))]
    oracle = [seeded(evaluated_summary("oracle", 0.9), i) for i in (0, 1)]
    groups = [
        Group("Env", "ppo", "baseline", (Path("x"),) * 3, tuple(baseline)),
        Group("Env", "ppo", "oracle", (Path("x"),) * 2, tuple(oracle)),
    ]
    rows = evaluation_table(groups).splitlines()[2:]
    assert "| 40.0 ± 26.5 |" in rows[0]  # the baseline's row keeps its three seeds
    assert rows[1].endswith("| +65.0 * |")  # against seeds 0 and 1's 25%, not all three's 40%


def test_the_matched_curves_are_drawn_for_one_seed_and_for_several(
    tmp_path: Path,
) -> None:
    import matplotlib.image

    from rl_trainer.reporting.evaluation_report import plot_matched_curves
    from rl_trainer.reporting.groups import Group

    def group(method: str, summaries: list[dict[str, Any]]) -> Group:
        return Group("Env", "ppo", method, (tmp_path,) * len(summaries), tuple(summaries))

    path = plot_matched_curves(
        "Env",
        [
            group("baseline", [evaluated_summary("none", 0.2)]),  # one seed: no band
            group("oracle", [evaluated_summary("oracle", 0.9, 1.0)] * 2),
        ],
        tmp_path / "curves.png",
    )
    assert matplotlib.image.imread(path).shape[:2] == (480, 840)  # 7 × 4 inches at 120 dpi


def test_a_seed_past_the_threshold_at_the_first_point_is_counted_apart_not_never() -> None:
    from rl_trainer.reporting.evaluation_report import evaluation_table
    from rl_trainer.reporting.groups import Group

    early = evaluated_summary("oracle", 0.9)
    early["evaluation"]["withheld"]["frames_to"] = {"50": None}
    early["evaluation"]["withheld"]["reached_by_first_point"] = ["50"]
    later = evaluated_summary("oracle", 0.9)
    groups = [
        Group("Env", "ppo", "baseline", (Path("x"),), (evaluated_summary("none", 0.2),)),
        Group("Env", "ppo", "oracle", (Path("x"),) * 2, (early, later)),
        Group("Env", "ppo", "oracle early", (Path("x"),) * 2, (early, early)),
    ]
    rows = evaluation_table(groups).splitlines()[2:]
    assert "| 750 (1 by the first point) |" in rows[1]  # not "(1 never)"
    assert "| 2 by the first point |" in rows[2]
    assert "| never |" in rows[0]  # the baseline's 20% never got there


def test_runs_at_two_budgets_are_each_set_beside_the_baseline_of_their_own() -> None:
    from rl_trainer.reporting.evaluation_report import evaluation_table
    from rl_trainer.reporting.groups import Group

    def at(summary: dict[str, Any], frames: int) -> dict[str, Any]:
        summary["evaluation"]["frames"] = [frames // 2, frames]
        return summary

    groups = [
        Group("Env", "ppo", "baseline", (Path("a"),), (at(evaluated_summary("none", 0.2), 1000),)),
        Group("Env", "ppo", "oracle", (Path("a"),), (at(evaluated_summary("oracle", 0.5), 1000),)),
        Group("Env", "ppo", "baseline", (Path("b"),), (at(evaluated_summary("none", 0.4), 5000),)),
        Group("Env", "ppo", "oracle", (Path("b"),), (at(evaluated_summary("oracle", 0.9), 5000),)),
    ]
    rows = evaluation_table(groups).splitlines()[2:]
    assert [row.split(" | ")[3] for row in rows] == ["1,000", "1,000", "5,000", "5,000"]
    assert rows[1].endswith("| +30.0 |")  # 50 against the 1,000-frame baseline's 20
    assert rows[3].endswith("| +50.0 |")  # 90 against the 5,000-frame baseline's 40, not 20
