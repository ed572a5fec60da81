"""hint-eval for TicTacToe: the square's symmetries, the references and the scores."""

from __future__ import annotations

import csv
import itertools
from pathlib import Path
from typing import cast

import httpx
import pytest
import tyro
from fastapi.testclient import TestClient

from hint_server.app import create_app
from hint_server.settings import Settings
from rl_trainer.domains.tictactoe.env import (
    EMPTY,
    O,
    X,
    is_terminal,
    legal_moves,
    oracle_move,
    solve,
)
from rl_trainer.domains.tictactoe.evaluate import (
    SYMMETRIES,
    Minimax,
    Position,
    Scores,
    equivalent_moves,
    game_positions,
    matches_symmetrically,
    run_tictactoe,
    score_hint,
    score_uniform,
    summary,
    transform,
)
from rl_trainer.evaluation.cli import EvalArgs

EMPTY_BOARD = (EMPTY,) * 9


def position(board: tuple[int, ...], game: int = 0) -> Position:
    return Position("random", game, 0, board, {}, {})


def test_the_symmetries_are_the_whole_dihedral_group() -> None:
    assert len(set(SYMMETRIES)) == 8
    for f, g in itertools.product(SYMMETRIES, repeat=2):
        assert tuple(f[g[k]] for k in range(9)) in SYMMETRIES  # closed under composition
    assert equivalent_moves(EMPTY_BOARD, 0) == {0, 2, 6, 8}
    assert equivalent_moves(EMPTY_BOARD, 1) == {1, 3, 5, 7}
    assert equivalent_moves(EMPTY_BOARD, 4) == {4}


def test_a_board_fixed_only_by_the_half_turn_matches_through_it() -> None:
    # X in two opposite corners, O on the middles between them: no reflection fixes this
    # board, only the half turn, so a check of the 4 reflections alone misses 2 ~ 6.
    board = (X, O, EMPTY, EMPTY, EMPTY, EMPTY, EMPTY, O, X)
    fixing = [g for g in SYMMETRIES if transform(board, g) == board]
    assert len(fixing) == 2
    assert matches_symmetrically(board, 2, 6)
    assert matches_symmetrically(board, 3, 5)
    assert not matches_symmetrically(board, 2, 3)
    assert not matches_symmetrically(board, 4, 2)


def test_an_occupied_cell_is_invalid_and_matches_nothing() -> None:
    board = (X, EMPTY, EMPTY, EMPTY, O, EMPTY, EMPTY, EMPTY, EMPTY)
    scores = Scores("v")
    score_hint(scores, position(board, 1), 0, [Minimax()])
    score_hint(scores, position(board, 2), None, [Minimax()])
    score_hint(scores, position(board, 2), oracle_move(board), [Minimax()])
    row = summary(scores, [Minimax()])
    assert row["invalid_moves_pct"] == pytest.approx(66.7)
    assert row["invalid_games_pct"] == 100.0
    assert row["minimax_exact_pct"] == pytest.approx(33.3)


def test_uniform_baseline_is_the_exact_expectation() -> None:
    # X to move can win at once in cell 2, the only optimal move; 5 cells are free.
    board = (X, X, EMPTY, O, O, EMPTY, EMPTY, EMPTY, EMPTY)
    assert solve(board).moves == (2,)
    scores = Scores("uniform")
    score_uniform(scores, position(board), [Minimax()])
    assert scores.hits["minimax_exact"] == pytest.approx(1 / 5)
    assert scores.hits["minimax_optimal"] == pytest.approx(1 / 5)
    empty = Scores("uniform")
    score_uniform(empty, position(EMPTY_BOARD), [Minimax()])
    # Every first move draws; the oracle's centre (its tie-break) is its own only image.
    assert empty.hits["minimax_optimal"] == pytest.approx(1.0)
    assert empty.hits["minimax_symmetric"] == pytest.approx(1 / 9)


def test_games_with_fixed_seeds_give_the_same_states_where_the_agent_moves() -> None:
    first = game_positions(["random", "heuristic"], [0, 1, 2])
    again = game_positions(["random", "heuristic"], [0, 1, 2])
    assert [p.board for p in first] == [p.board for p in again]
    assert {p.game for p in first} == {
        f"{o}:{s}" for o in ("random", "heuristic") for s in range(3)
    }
    for p in first:
        assert not is_terminal(p.board)
        assert legal_moves(p.board)
        assert p.info["oracle_action"] in solve(p.board).moves


def test_a_tictactoe_evaluation_against_the_mock(tmp_path: Path) -> None:
    # The mock's TicTacToe rule is the heuristic, so its variants must score exactly as the
    # heuristic baseline, listed or not.
    args = tyro.cli(
        EvalArgs,
        args=[
            *("--domain", "tictactoe", "--seeds", "0", "1", "2", "--out", str(tmp_path)),
            *("--encodings", "matrix_symbolic", "--promptings", "zero_shot"),
            *("--dqn-frames", "200"),
        ],
    )
    settings = Settings(backend="mock")
    with TestClient(create_app(settings)) as client:
        table = run_tictactoe(cast(httpx.Client, client), args)
    assert "baseline: uniform legal move" in table
    assert (tmp_path / "dqn.pt").stat().st_size > 0
    rows = {r["variant"]: r for r in csv_rows(tmp_path / "tictactoe_eval.csv")}
    heuristic = rows["baseline: win/block/centre/corner"]
    for listed in ("True", "False"):
        mock = rows[f"matrix_symbolic/zero_shot/primitive/{listed}"]
        assert mock["invalid_moves_pct"] == "0.0"
        for key in ("minimax_exact_pct", "minimax_optimal_pct", "minimax_symmetric_pct"):
            assert mock[key] == heuristic[key]
        assert mock["dqn_exact_pct"] == heuristic["dqn_exact_pct"]
    states = csv_rows(tmp_path / "tictactoe_eval_states.csv")
    assert len(states) == 2 * int(heuristic["states"])
    assert {s["game"].split(":")[0] for s in states} == {"random", "heuristic"}


def test_malformed_answers_count_as_invalid_moves_and_games(tmp_path: Path) -> None:
    args = tyro.cli(
        EvalArgs,
        args=[
            *("--domain", "tictactoe", "--seeds", "0", "1", "2", "3", "--out", str(tmp_path)),
            *("--encodings", "vector_numeric", "--promptings", "few_shot"),
            *("--available-actions", "False", "--dqn-frames", "200"),
        ],
    )
    settings = Settings(backend="mock", mock_malformed_rate=0.3, mock_seed=1)
    with TestClient(create_app(settings)) as client:
        run_tictactoe(cast(httpx.Client, client), args)
    states = csv_rows(tmp_path / "tictactoe_eval_states.csv")
    invalid = [s for s in states if s["hint"] == ""]
    assert invalid
    assert {s["reason"] for s in invalid} == {"invalid_output"}
    [row] = [r for r in csv_rows(tmp_path / "tictactoe_eval.csv") if "vector" in r["variant"]]
    assert float(row["invalid_moves_pct"]) == pytest.approx(
        100 * len(invalid) / len(states), abs=0.05
    )
    games = {s["game"] for s in states}
    bad_games = {s["game"] for s in invalid}
    assert float(row["invalid_games_pct"]) == pytest.approx(
        100 * len(bad_games) / len(games), abs=0.05
    )


def csv_rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))
