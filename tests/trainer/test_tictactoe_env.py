"""TicTacToe's pieces: the oracle against an independent search over every reachable
position, the heuristic's rules, the opponents, and the single-agent adapter."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest

from rl_trainer.domains.tictactoe.env import (
    EMPTY,
    EMPTY_BOARD,
    Board,
    IllegalMoveError,
    O,
    TicTacToeEnv,
    X,
    board_of,
    heuristic_move,
    is_terminal,
    legal_moves,
    observe,
    oracle_move,
    solve,
    to_move,
    winner,
)


def reachable() -> list[Board]:
    """Every position reachable from the empty board, by breadth-first search."""
    seen = {EMPTY_BOARD}
    queue = deque([EMPTY_BOARD])
    while queue:
        board = queue.popleft()
        if winner(board) is not None:
            continue
        mark = X if board.count(X) == board.count(O) else O
        for k in range(9):
            if board[k] == EMPTY:
                child = (*board[:k], mark, *board[k + 1 :])
                if child not in seen:
                    seen.add(child)
                    queue.append(child)
    return sorted(seen)


def values_for_x(boards: list[Board]) -> dict[Board, int]:
    """Plain minimax from X's side, bottom-up: the fullest boards first, no recursion."""
    value: dict[Board, int] = {}
    for board in sorted(boards, key=lambda b: -sum(c != EMPTY for c in b)):
        w = winner(board)
        if w is not None:
            value[board] = 1 if w == X else -1
        elif EMPTY not in board:
            value[board] = 0
        else:
            mark = X if board.count(X) == board.count(O) else O
            children = [
                value[(*board[:k], mark, *board[k + 1 :])] for k in range(9) if board[k] == EMPTY
            ]
            value[board] = max(children) if mark == X else min(children)
    return value


BOARDS = reachable()


def test_the_game_has_5478_positions_of_which_4520_are_not_final() -> None:
    assert len(BOARDS) == 5478
    assert sum(not is_terminal(b) for b in BOARDS) == 4520
    finals = [winner(b) for b in BOARDS if is_terminal(b)]
    assert (finals.count(X), finals.count(O), finals.count(None)) == (626, 316, 16)


def test_negamax_agrees_with_an_independent_minimax_on_every_position() -> None:
    x_value = values_for_x(BOARDS)
    for board in BOARDS:
        side = 1 if to_move(board) == X else -1
        solution = solve(board)
        if is_terminal(board):
            assert solution.moves == ()
            continue
        assert solution.value == side * x_value[board], board
        optimal = {
            k
            for k in legal_moves(board)
            if side * x_value[(*board[:k], to_move(board), *board[k + 1 :])] == solution.value
        }
        assert set(solution.moves) == optimal, board
        assert set(solution.fastest) <= optimal, board
        preferred = [m for m in (4, 0, 2, 6, 8, 1, 3, 5, 7) if m in solution.fastest]
        assert oracle_move(board) == preferred[0]  # the fixed tie-break


def wins_at_once(board: Board, cell: int) -> bool:
    return winner((*board[:cell], to_move(board), *board[cell + 1 :])) is not None


def test_the_oracle_hints_the_win_at_hand_rather_than_a_slower_one() -> None:
    at_hand: Board = (0, 2, 0, 1, 0, 2, 1, 2, 1)  # X to move: cell 0 completes 0-3-6 now
    assert solve(at_hand).value == 1
    assert 4 in solve(at_hand).moves  # a win too, two moves later
    assert oracle_move(at_hand) == 0
    for board in BOARDS:
        if is_terminal(board):
            continue
        if any(wins_at_once(board, k) for k in legal_moves(board)):
            assert wins_at_once(board, oracle_move(board)), board


def test_a_lost_position_is_hinted_the_slowest_loss() -> None:
    delayed = 0
    for board in BOARDS:
        if is_terminal(board):
            continue

        def loses_at_once(cell: int, board: Board = board) -> bool:
            after = (*board[:cell], to_move(board), *board[cell + 1 :])
            return not is_terminal(after) and any(
                wins_at_once(after, k) for k in legal_moves(after)
            )

        if not all(loses_at_once(k) for k in legal_moves(board)):
            assert not loses_at_once(oracle_move(board)), board
            delayed += solve(board).value == -1
    assert delayed > 0  # lost positions where a block delays the loss were checked


def test_perfect_play_draws_and_every_first_move_keeps_the_draw() -> None:
    assert solve(EMPTY_BOARD).value == 0
    assert solve(EMPTY_BOARD).moves == tuple(range(9))
    # X in a corner, O on an adjacent edge: X wins, and the oracle knows how.
    assert solve((X, O, 0, 0, 0, 0, 0, 0, 0)).value == 1


@pytest.mark.parametrize(
    ("board", "move", "why"),
    [
        ((X, X, 0, O, O, 0, 0, 0, 0), 2, "win before blocking"),
        ((O, O, 0, X, 0, 0, X, 0, 0), 2, "block"),
        ((X, 0, 0, 0, 0, 0, 0, 0, 0), 4, "centre"),
        ((0, 0, 0, 0, X, 0, 0, 0, 0), 0, "corner"),
    ],
)
def test_the_heuristic_wins_else_blocks_else_centre_else_corner(
    board: Board, move: int, why: str
) -> None:
    assert heuristic_move(board) == move, why


def test_the_heuristic_blocks_the_first_threat_in_action_order() -> None:
    board: Board = (X, 0, O, 0, O, 0, X, 0, X)  # X threatens cells 3 and 7; O to move
    assert heuristic_move(board) == 3


def test_board_of_inverts_observe_on_every_position_with_a_move_due() -> None:
    for board in BOARDS:
        if not is_terminal(board):
            vector = observe(board, to_move(board))
            assert vector.shape == (36,)
            assert board_of(vector) == board


def play_out(
    env: TicTacToeEnv, seed: int, policy: str = "oracle"
) -> tuple[float, dict[str, object]]:
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    while True:
        mask = info["action_mask"]
        assert np.array_equal(mask, env.action_masks())
        assert np.array_equal(obs["board"][27:], mask)
        if policy == "oracle":
            action = info["oracle_action"]
        else:
            action = int(rng.choice(np.flatnonzero(mask)))
        obs, reward, terminated, truncated, info = env.step(action)
        assert not truncated
        if terminated:
            assert "oracle_action" not in info
            assert not obs["board"][27:].any()
            return reward, info
        assert reward == 0.0
        assert "is_success" not in info


def test_the_oracle_never_loses_to_random_and_always_draws_with_minimax() -> None:
    env = TicTacToeEnv("random", oracle=True)
    results = [play_out(env, seed) for seed in range(100)]
    assert min(r for r, _ in results) >= 0
    assert sum(r for r, _ in results) > 80  # a perfect player wins nearly every game
    assert {info["seat"] for _, info in results} == {"first", "second"}
    for reward, info in results:
        assert info["is_success"] == (reward == 1)
        assert info["outcome"] == {1: "win", 0: "draw", -1: "loss"}[int(reward)]
    env = TicTacToeEnv("minimax", oracle=True)
    assert {play_out(env, seed)[0] for seed in range(30)} == {0.0}


def test_random_play_against_minimax_never_wins_and_loses_often() -> None:
    env = TicTacToeEnv("minimax", seat="first")
    rewards = [play_out(env, seed, policy="random")[0] for seed in range(60)]
    assert max(rewards) <= 0
    assert rewards.count(-1.0) > 30


def test_the_observation_is_mine_empty_theirs_in_action_order() -> None:
    env = TicTacToeEnv("heuristic", seat="second")
    obs, _ = env.reset(seed=0)
    assert env.board == (0, 0, 0, 0, X, 0, 0, 0, 0)  # the heuristic opens in the centre
    cells = obs["board"][:27].reshape(9, 3)
    assert cells[4].tolist() == [0, 0, 1]  # theirs
    assert cells[0].tolist() == [0, 1, 0]
    obs, *_ = env.step(0)
    assert obs["board"][:27].reshape(9, 3)[0].tolist() == [1, 0, 0]  # mine
    # PettingZoo's own view of the same board: its squares, reshaped to 3×3.
    planes = env.game.observe("player_2")["observation"]
    assert np.array_equal(planes[..., 0].reshape(-1), obs["board"][:27].reshape(9, 3)[:, 0])


def test_a_masked_move_is_an_error_not_a_silent_fix() -> None:
    env = TicTacToeEnv("heuristic", seat="second")
    env.reset(seed=0)
    with pytest.raises(IllegalMoveError, match="action 4 is not legal"):
        env.step(4)
    env.reset(seed=0)
    while True:
        *_, terminated, _, _ = env.step(int(np.flatnonzero(env.action_masks())[0]))
        if terminated:
            break
    with pytest.raises(IllegalMoveError):
        env.step(0)


def test_self_play_uses_the_pushed_copy_and_rejects_its_illegal_moves() -> None:
    env = TicTacToeEnv("self", seat="second")
    env.reset(seed=0)  # no copy yet: a random opening
    seen: list[Board] = []

    def last_free(obs: dict[str, np.ndarray], mask: np.ndarray) -> int:
        seen.append(board_of(obs["board"]))
        return int(np.flatnonzero(mask)[-1])

    env.set_opponent_policy(last_free)
    env.reset(seed=1)
    assert env.board == (0, 0, 0, 0, 0, 0, 0, 0, X)
    assert seen == [EMPTY_BOARD]
    env.set_opponent_policy(lambda obs, mask: 8)
    with pytest.raises(IllegalMoveError, match="frozen agent"):
        env.step(0)
    with pytest.raises(TypeError):
        TicTacToeEnv("random").set_opponent_policy(last_free)


def test_workers_compute_the_oracle_and_take_pushed_policies() -> None:
    from stable_baselines3.common.vec_env import SubprocVecEnv

    venv = SubprocVecEnv(
        [lambda: TicTacToeEnv("self", seat="second", oracle=True)] * 2, start_method="fork"
    )
    try:
        venv.env_method("set_opponent_policy", _first_free)
        venv.reset()
        # The copy opened in cell 0; O's only moves that keep the draw are the centre's.
        assert [info["oracle_action"] for info in venv.reset_infos] == [4, 4]
        masks = np.stack(venv.env_method("action_masks"))
        assert masks[:, 0].tolist() == [False, False]  # the copy opened in cell 0
    finally:
        venv.close()


def _first_free(obs: dict[str, np.ndarray], mask: np.ndarray) -> int:
    return int(np.flatnonzero(mask)[0])
