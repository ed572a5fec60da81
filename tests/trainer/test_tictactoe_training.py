"""Short TicTacToe runs end to end: the masked DQN and MaskablePPO against each kind of
opponent, the saved greedy policy, and the report's win/draw/loss rates."""

from __future__ import annotations

import csv
import json
from dataclasses import replace
from pathlib import Path

import pytest

from rl_trainer.algos.masked_dqn import GreedyPolicy
from rl_trainer.core.local_server import local_hint_server
from rl_trainer.domains.tictactoe.env import TicTacToeEnv
from rl_trainer.reporting.report import report
from rl_trainer.running.run import run_one, train
from rl_trainer.running.settings import POLICY_FILE
from rl_trainer.running.sweep import load_runs
from rl_trainer.train import TrainArgs

CONFIG = Path(__file__).parents[2] / "configs" / "tictactoe.yaml"


def short(tmp_path: Path, **changes: object) -> TrainArgs:
    # One torch thread: these networks are tiny, and on a busy machine a second thread
    # only waits for a core.
    args = TrainArgs(
        domain="tictactoe",
        frames=400,
        n_envs=4,
        out=tmp_path,
        progress=False,
        plot=False,
        torch_threads=1,
    )
    return replace(args, **changes)  # type: ignore[arg-type]


def returns(run: Path) -> list[float]:
    with (run / "episodes.csv").open() as f:
        return [float(r["episode_return"]) for r in csv.DictReader(f)]


def test_the_masked_dqn_trains_with_oracle_hints_and_saves_its_policy(tmp_path: Path) -> None:
    [result] = train(short(tmp_path, algo="dqn", hints="oracle"))
    run = result.run_dir
    assert run == tmp_path / "tictactoe_v3-vs-random" / "dqn-oracle_f1" / "seed0"
    assert result.summary["opponent"] == "random"
    assert result.summary["hint_available"] == pytest.approx(1.0)
    games = returns(run)
    assert len(games) == result.summary["episodes"] > 50
    assert set(games) <= {-1.0, 0.0, 1.0}
    policy = GreedyPolicy.load(run / POLICY_FILE)
    obs, info = TicTacToeEnv().reset(seed=0)
    assert info["action_mask"][policy.act(obs, info["action_mask"])]


@pytest.mark.parametrize(
    ("algo", "hints", "opponent", "encoding"),
    [
        ("ppo", "random", "self", "index"),
        ("dqn", "noisy", "self", "index"),
        ("ppo", "none", "heuristic", "onehot"),
        ("dqn", "none", "minimax", "onehot"),
        ("reinforce", "oracle", "self", "onehot"),
    ],
)
def test_each_masked_algorithm_plays_each_opponent(
    tmp_path: Path, algo: str, hints: str, opponent: str, encoding: str
) -> None:
    # The env raises on a masked move: finishing the run means none was tried.
    args = short(
        tmp_path,
        algo=algo,
        hints=hints,
        opponent=opponent,
        hint_encoding=encoding,
        self_play_every=10,
    )
    [result] = train(args)
    assert result.summary["episodes"] > 30
    assert f"vs-{opponent}" in str(result.run_dir)
    if opponent == "minimax":
        assert max(returns(result.run_dir)) <= 0  # nobody beats perfect play


@pytest.mark.slow  # a local hint server starts
def test_llm_hints_come_from_the_servers_tictactoe_domain(tmp_path: Path) -> None:
    with local_hint_server(["--backend", "mock"]) as url:
        result = run_one(short(tmp_path, algo="dqn", hints="llm", hint_every=2), 0, url)
    client = result.summary["client"]
    assert client["hints"] > 0
    assert client["fallbacks"] == {}
    assert set(client["sources"]) <= {"mock", "cache"}
    assert result.summary["hint_unavailable"] == {}


def test_algorithms_that_do_not_mask_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="does not mask"):
        train(short(tmp_path, algo="a2c"))


def test_the_report_gives_win_draw_and_loss_rates_per_opponent(tmp_path: Path) -> None:
    for opponent in ("random", "minimax"):
        train(short(tmp_path, algo="dqn", opponent=opponent, seeds=(0, 1), frames=200))
    text = report(tmp_path)
    rows = [line for line in text.splitlines() if line.startswith("| tictactoe_v3-vs-")]
    table = [r for r in rows if r.count("|") == 9]  # the win/draw/loss table
    assert {r.split(" | ")[0] for r in table} == {
        "| tictactoe_v3-vs-random",
        "| tictactoe_v3-vs-minimax",
    }
    minimax = next(r for r in table if "minimax" in r)
    assert " | 0.0 ± 0.0 | " in minimax  # no wins against perfect play
    assert (tmp_path / "tictactoe_v3-vs-random_curves.png").stat().st_size > 0


def test_the_sweep_config_names_the_thesis_methods() -> None:
    runs, _ = load_runs(CONFIG)
    methods = {(a.hints, a.hint_every, a.hint_encoding) for a, _ in runs}
    assert {("none", 1, "onehot"), ("oracle", 1, "onehot"), ("oracle", 5, "onehot")} <= methods
    assert {("llm", 5, "onehot"), ("llm", 10, "onehot"), ("random", 1, "onehot")} <= methods
    assert ("oracle", 1, "index") in methods
    assert {a.domain for a, _ in runs} == {"tictactoe"}
    assert len({s for _, s in runs}) >= 2
    assert json.dumps([str(a.out) for a, _ in runs])
