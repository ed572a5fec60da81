"""DoND on the trainer's CLI and in training: the structured hint encoding, the hint's
confidence in its features, masked REINFORCE."""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
import tyro
from stable_baselines3.common.vec_env import DummyVecEnv

from hintrl_schemas import Hint, HintSource
from hintrl_schemas.domains.dond import ACTIONS, Act, action_index
from rl_trainer.algos.models import build_model
from rl_trainer.algos.reinforce import Reinforce
from rl_trainer.core.hint_sources import HintQuery, OracleHints
from rl_trainer.core.wrappers import HintObservation
from rl_trainer.domains import get_domain
from rl_trainer.reporting.report import report
from rl_trainer.resolution import resolved
from rl_trainer.running.parts import make_vec_env
from rl_trainer.running.runlog import FIELDS
from rl_trainer.running.sweep import load_runs
from rl_trainer.train import TrainArgs


def test_structured_hint_encoding_is_accepted_on_the_cli_for_dond() -> None:
    args = tyro.cli(
        TrainArgs, args=["--domain", "dond", "--hint-encoding", "structured", "--net-arch", "64"]
    )
    assert resolved(args).hint_encoding == "structured"
    assert args.net_arch == (64,)
    by_env = tyro.cli(TrainArgs, args=["--env", "DoND-random-v0", "--hint-encoding", "index"])
    assert resolved(by_env).domain == "dond"


@pytest.mark.parametrize("domain", ["minigrid", "tictactoe"])
def test_a_domain_without_structured_hints_refuses_them_by_name(domain: str) -> None:
    args = tyro.cli(TrainArgs, args=["--domain", domain, "--hint-encoding", "structured"])
    with pytest.raises(ValueError, match=rf"{domain} has no hint encoding 'structured'.*onehot"):
        resolved(args)


class Confident:
    """Hints the expert's action with a set confidence (None: the source gives none)."""

    needs_oracle = True

    def __init__(self, confidence: float | None) -> None:
        self.confidence = confidence

    def hints(self, queries: Sequence[HintQuery]) -> list[Hint]:
        return [
            Hint(
                action=q.oracle_action,
                action_name=ACTIONS[q.oracle_action] if q.oracle_action is not None else None,
                confidence=self.confidence,
                available=True,
                source=HintSource.model,
            )
            for q in queries
        ]


def dond_venv(provider: Confident, **kwargs: Any) -> HintObservation:
    domain = get_domain("dond")
    venv = DummyVecEnv([lambda: domain.make_env(oracle=True)] * 2)
    venv.seed(0)
    return HintObservation(venv, provider, encoding="structured", domain=domain, **kwargs)


@pytest.mark.parametrize(("given", "shown"), [(0.3, 0.3), (None, 1.0), (1.7, 1.0)])
def test_the_hints_confidence_enters_the_structured_features(
    given: float | None, shown: float
) -> None:
    obs = dond_venv(Confident(given)).reset()
    assert isinstance(obs, dict)
    assert obs["hint"][:, 8].tolist() == pytest.approx([shown, shown])
    assert obs["hint"][:, 0:5].sum(axis=1).tolist() == [1.0, 1.0]  # one act each


def test_held_hints_keep_their_confidence_and_neutral_ones_have_none() -> None:
    held = dond_venv(Confident(0.25), hint_every=3, mode="hold")
    neutral = dond_venv(Confident(0.25), hint_every=3)
    obs = held.reset()
    neutral.reset()
    assert isinstance(obs, dict)
    # Asking for every item: the heuristic partner refuses and counters, so the talk goes on.
    greedy = np.array([action_index(Act.PROPOSE, tuple(w[0:3])) for w in obs["wire"]])
    obs_held, _, dones, _ = held.step(greedy)
    obs_neutral, _, _, _ = neutral.step(greedy)
    assert isinstance(obs_held, dict)
    assert isinstance(obs_neutral, dict)
    live = [i for i in range(2) if not dones[i]]
    assert live
    for i in live:
        assert obs_held["hint"][i, 8] == pytest.approx(0.25)
        assert obs_held["hint_available"][i, 0] == 1.0
        assert obs_neutral["hint"][i].tolist() == [0.0] * 9


def illegal_endings(masked: bool, tmp_path: Path) -> tuple[int, int]:
    """(episodes, those ended by an illegal action) in a short REINFORCE run on DoND with
    structured expert hints."""
    args = resolved(
        TrainArgs(
            domain="dond",
            algo="reinforce",
            hints="oracle",
            hint_encoding="structured",
            n_envs=4,
        )
    )
    venv = HintObservation(
        make_vec_env(args, 0, oracle=True),
        OracleHints(ACTIONS),
        encoding="structured",
        domain=get_domain("dond"),
    )
    if masked:
        model = build_model(args, venv, 0, tmp_path / "tb")
        assert isinstance(model, Reinforce)
        assert model.masked
    else:
        model = Reinforce(venv, seed=0, features_extractor=get_domain("dond").features_extractor())
    ended: list[bool] = []

    def on_step(frames: int, infos: list[dict[str, Any]]) -> None:
        ended.extend(bool(i["illegal_action"]) for i in infos if "illegal_action" in i)

    model.learn(600, on_step=on_step)
    venv.close()
    return len(ended), sum(ended)


def test_masked_reinforce_never_takes_an_illegal_dond_action(tmp_path: Path) -> None:
    episodes, illegal = illegal_endings(True, tmp_path)
    assert episodes > 50
    assert illegal == 0
    # Unmasked, most of the 129 actions are illegal in any state: the check can fail.
    episodes, illegal = illegal_endings(False, tmp_path)
    assert illegal > episodes / 2


def test_the_dond_config_trains_the_thesis_network(tmp_path: Path) -> None:
    runs, _ = load_runs(Path("configs/dond.yaml"), out=tmp_path)
    args = resolved(runs[0][0])
    assert args.net_arch is not None
    assert (tuple(args.net_arch), args.learning_rate) == ((64,), 3e-4)
    venv = make_vec_env(replace(args, n_envs=1), 0, oracle=False)
    model = build_model(args, venv, 0, tmp_path / "tb")
    venv.close()
    assert model.learning_rate == pytest.approx(3e-4)
    hidden = [m for m in model.policy.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    assert [m.out_features for m in hidden] == [64]


def fake_run(root: Path, seed: int, returns: Sequence[float]) -> None:
    run = root / "DoND-heuristic-v0" / "ppo-baseline" / f"seed{seed}"
    run.mkdir(parents=True)
    with (run / "episodes.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS)
        writer.writeheader()
        for k, r in enumerate(returns):
            writer.writerow(
                {"frames": 10 * (k + 1), "episode_return": r, "length": 10, "success": r > 0}
                | {"hint_available": "", "hint_followed": ""}
            )
    summary = {"env": "DoND-heuristic-v0", "domain": "dond", "algo": "ppo", "method": "baseline"}
    (run / "summary.json").write_text(json.dumps(summary | {"seed": seed, "frames": 10 * 300}))


def test_the_report_gives_dond_rolling_return_and_deal_rate_over_seeds(tmp_path: Path) -> None:
    # Seed 0 ends on 100 deals worth 6; seed 1 on 50 deals worth 8 and 50 without a deal.
    fake_run(tmp_path, 0, [0.0] * 200 + [6.0] * 100)
    fake_run(tmp_path, 1, [9.0] * 200 + [8.0, 0.0] * 50)
    text = report(tmp_path)
    [row] = [line for line in text.splitlines() if line.count("|") == 7 and "DoND" in line]
    # ± the sample standard deviation over the two seeds (ddof 1)
    assert row.split(" | ")[1:] == ["ppo", "baseline", "2", "5.00 ± 1.41", "75.0 ± 35.4 |"]
    assert (tmp_path / "DoND-heuristic-v0_return.png").stat().st_size > 0
