"""TicTacToe for one agent: PettingZoo's ``tictactoe_v3`` against a chosen opponent, the
perfect oracle (memoized negamax) and the opponents (random, heuristic, minimax, self).

A board is PettingZoo's ``squares`` as a tuple: cell k is action k, 0 empty, 1 X (the first
player, ``player_1``), 2 O. PettingZoo's own observation is ``squares.reshape(3, 3)``.

>>> env = TicTacToeEnv(opponent="heuristic", seat="first", oracle=True)
>>> obs, info = env.reset(seed=0)
>>> obs["board"].shape, info["oracle_action"], int(info["action_mask"].sum())
((36,), 4, 9)
>>> solve((1, 1, 0, 2, 2, 0, 0, 0, 0))  # X to move wins at once in cell 2
Solution(value=1, moves=(2,), score=5, fastest=(2,))
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, Protocol

import gymnasium as gym
import numpy as np
from gymnasium import spaces

Board = tuple[int, ...]
EMPTY, X, O = 0, 1, 2  # noqa: E741 - the game's own names for its marks
CELLS = 9
OBS_DIM = 4 * CELLS
"""(mine, empty, theirs) per cell in action order, then the 9-value mask of legal moves."""
LINES = ((0, 1, 2), (3, 4, 5), (6, 7, 8), (0, 3, 6), (1, 4, 7), (2, 5, 8), (0, 4, 8), (2, 4, 6))
CENTRE = 4
CORNERS = (0, 2, 6, 8)
TIE_BREAK = (CENTRE, *CORNERS, 1, 3, 5, 7)
"""The oracle's order among equally good moves: the centre, the corners, the edges."""
EMPTY_BOARD: Board = (EMPTY,) * CELLS

OpponentName = Literal["random", "heuristic", "minimax", "self"]
Seat = Literal["random", "first", "second"]
Outcome = Literal["win", "draw", "loss"]


class IllegalMoveError(ValueError):
    """A move on an occupied cell, or after the game ended: the action mask forbids it."""


# The game -------------------------------------------------------------------------------------


def to_move(board: Board) -> int:
    """The mark of the player to move: X moves first, so X whenever the counts are equal."""
    return X if board.count(X) == board.count(O) else O


def other(mark: int) -> int:
    return O if mark == X else X


def winner(board: Board) -> int | None:
    for a, b, c in LINES:
        if board[a] != EMPTY and board[a] == board[b] == board[c]:
            return board[a]
    return None


def is_terminal(board: Board) -> bool:
    return winner(board) is not None or EMPTY not in board


def legal_moves(board: Board) -> tuple[int, ...]:
    """The empty cells, in action order; none once the game is over."""
    if is_terminal(board):
        return ()
    return tuple(k for k in range(CELLS) if board[k] == EMPTY)


def play(board: Board, cell: int) -> Board:
    if cell not in legal_moves(board):
        raise IllegalMoveError(f"cell {cell} is not a legal move on {board}")
    return (*board[:cell], to_move(board), *board[cell + 1 :])


def mask_of(board: Board) -> np.ndarray:
    mask = np.zeros(CELLS, dtype=bool)
    mask[list(legal_moves(board))] = True
    return mask


def observe(board: Board, me: int) -> np.ndarray:
    """The 36 values an agent playing ``me`` sees: (mine, empty, theirs) per cell, the mask."""
    cells = np.asarray(board)
    triplets = np.stack([cells == me, cells == EMPTY, cells == other(me)], axis=1)
    return np.concatenate([triplets.reshape(-1), mask_of(board)]).astype(np.float32)


def board_of(observation: np.ndarray) -> Board:
    """The board an ``observe`` vector shows, where the agent is to move.

    The agent's mark follows from the counts: X moves when they are equal. (On a final board
    with equal counts either seat may be the agent's; no hint is asked for there.)
    """
    triplets = np.asarray(observation[: 3 * CELLS]).reshape(CELLS, 3) > 0.5
    me = X if triplets[:, 0].sum() >= triplets[:, 2].sum() else O
    return tuple(
        me if triplets[k, 0] else other(me) if triplets[k, 2] else EMPTY for k in range(CELLS)
    )


# The oracle -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Solution:
    value: int
    """+1, 0 or −1: the result of perfect play for the player to move."""
    moves: tuple[int, ...]
    """Every move that keeps that value, in action order (empty at a final board)."""
    score: int
    """The value weighted by how soon the game ends: ±(1 + the cells left empty when it is
    won), 0 for a draw; a sooner win scores higher, a later loss less low."""
    fastest: tuple[int, ...]
    """The moves of ``moves`` that keep ``score``: the soonest win, or the latest loss."""


@functools.cache
def solve(board: Board) -> Solution:
    """Negamax over the whole game tree, memoized: 5,478 reachable positions in all."""
    if winner(board) is not None:
        # The player who just moved has won, with this many cells still empty.
        return Solution(-1, (), -(1 + board.count(EMPTY)), ())
    moves = legal_moves(board)
    if not moves:
        return Solution(0, (), 0, ())
    scores = {m: -solve(play(board, m)).score for m in moves}
    best = max(scores.values())
    value = (best > 0) - (best < 0)
    return Solution(
        value,
        tuple(m for m in moves if (scores[m] > 0) - (scores[m] < 0) == value),
        best,
        tuple(m for m in moves if scores[m] == best),
    )


def oracle_move(board: Board) -> int:
    """The oracle's hint: of the moves that win soonest (or lose latest), the one that comes
    first in ``TIE_BREAK``. (Lowest index first would make cell 0 the hint wherever every move
    draws, the empty board included.) A slower win keeps the value too, but hinting it where
    a win is at hand teaches the agent to walk past it."""
    moves = solve(board).fastest
    if not moves:
        raise IllegalMoveError(f"no move left on the final board {board}")
    return next(m for m in TIE_BREAK if m in moves)


def heuristic_move(board: Board) -> int:
    """Win, else block, else the centre, else a corner, else the first free cell."""
    moves = legal_moves(board)
    if not moves:
        raise IllegalMoveError(f"no move left on the final board {board}")
    me = to_move(board)
    for mark in (me, other(me)):  # complete a line of mine, else one of theirs
        for m in moves:
            if winner((*board[:m], mark, *board[m + 1 :])) == mark:
                return m
    if CENTRE in moves:
        return CENTRE
    return next((c for c in CORNERS if c in moves), moves[0])


# The opponents --------------------------------------------------------------------------------


Policy = Callable[[dict[str, np.ndarray], np.ndarray], int]
"""A frozen agent: from what it sees (``{"board": observe(...)}``, without hint keys) and
the legal moves' mask to a cell (``GreedyPolicy.act``, ``rl_trainer.algos.self_play``)."""


class Opponent(Protocol):
    def move(self, board: Board, rng: np.random.Generator) -> int: ...


class RandomOpponent:
    def move(self, board: Board, rng: np.random.Generator) -> int:
        return int(rng.choice(legal_moves(board)))


class HeuristicOpponent:
    def move(self, board: Board, rng: np.random.Generator) -> int:
        return heuristic_move(board)


class MinimaxOpponent:
    """Perfect play; a uniform choice among the optimal moves, so that games differ."""

    def move(self, board: Board, rng: np.random.Generator) -> int:
        return int(rng.choice(solve(board).moves))


class SelfPlayOpponent:
    """A frozen copy of the agent; random until the trainer pushes the first copy."""

    def __init__(self) -> None:
        self.policy: Policy | None = None

    def move(self, board: Board, rng: np.random.Generator) -> int:
        if self.policy is None:
            return RandomOpponent().move(board, rng)
        cell = int(self.policy({"board": observe(board, to_move(board))}, mask_of(board)))
        if cell not in legal_moves(board):
            raise IllegalMoveError(f"the frozen agent chose cell {cell} on {board}")
        return cell


def make_opponent(name: OpponentName) -> Opponent:
    opponents: dict[str, Callable[[], Opponent]] = {
        "random": RandomOpponent,
        "heuristic": HeuristicOpponent,
        "minimax": MinimaxOpponent,
        "self": SelfPlayOpponent,
    }
    if name not in opponents:
        raise ValueError(f"unknown opponent {name!r}; choose one of {sorted(opponents)}")
    return opponents[name]()


# The single-agent adapter ---------------------------------------------------------------------


class TicTacToeEnv(gym.Env[dict[str, Any], np.int64]):
    """One seat of PettingZoo's ``tictactoe_v3``; the opponent moves inside ``step``.

    Reward +1/0/−1 at the end. The observation is ``{"board": observe(board, me)}`` (a Dict,
    so that the hint wrapper can add its keys). Every info has ``action_mask`` and ``seat``
    (``"first"`` is X); with ``oracle=True`` the oracle's move while the game goes on; the
    final step's info has ``is_success`` (a win) and ``outcome``. ``action_masks()`` serves
    sb3-contrib's MaskablePPO. A move the mask forbids raises ``IllegalMoveError``.
    For ``opponent="self"``, the trainer pushes each refreshed copy of its agent with
    ``set_opponent_policy`` (through ``VecEnv.env_method`` in worker processes).
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 - gymnasium's own attribute

    def __init__(
        self, opponent: OpponentName = "random", *, seat: Seat = "random", oracle: bool = False
    ) -> None:
        import pettingzoo

        if seat not in ("random", "first", "second"):
            raise ValueError(f"seat must be random, first or second, got {seat!r}")
        self.game: Any = pettingzoo.make("aec", "classic/tictactoe-v3")
        self.opponent_name = opponent
        self.opponent = make_opponent(opponent)
        self.seat_choice = seat
        self.oracle = oracle
        self.observation_space = spaces.Dict(
            {"board": spaces.Box(0.0, 1.0, (OBS_DIM,), dtype=np.float32)}
        )
        self.action_space = spaces.Discrete(CELLS)
        self._agent = "player_1"
        self._seat: Seat = "first"
        self._over = True

    # Gymnasium --------------------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        self.game.reset(seed=seed)
        if self.seat_choice == "random":
            self._seat = "first" if self.np_random.random() < 0.5 else "second"
        else:
            self._seat = self.seat_choice
        self._agent = "player_1" if self._seat == "first" else "player_2"
        self._over = False
        if self._seat == "second":
            self._opponent_moves()
        return self._observation(), self._info()

    def step(
        self, action: np.int64 | int
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        cell = int(action)
        if self._over or cell not in legal_moves(self.board):
            raise IllegalMoveError(
                f"action {cell} is not legal on {self.board}: mask it (see action_masks())"
            )
        self.game.step(cell)
        if not self._game_over():
            self._opponent_moves()
        info = self._info()
        if not self._game_over():
            return self._observation(), 0.0, False, False, info
        self._over = True
        reward = float(self.game.rewards[self._agent])
        outcome: Outcome = "win" if reward > 0 else "loss" if reward < 0 else "draw"
        info |= {"is_success": outcome == "win", "outcome": outcome}
        return self._observation(), reward, True, False, info

    # Masks and self-play ----------------------------------------------------------------------

    def action_masks(self) -> np.ndarray:
        return mask_of(self.board)

    def set_opponent_policy(self, policy: Policy) -> None:
        if not isinstance(self.opponent, SelfPlayOpponent):
            raise TypeError(f"the opponent is {self.opponent_name!r}, not a self-play copy")
        self.opponent.policy = policy

    # Internals --------------------------------------------------------------------------------

    @property
    def board(self) -> Board:
        return tuple(int(s) for s in self.game.unwrapped.board.squares)

    @property
    def mark(self) -> int:
        return X if self._seat == "first" else O

    def _game_over(self) -> bool:
        return bool(self.game.terminations[self._agent])

    def _opponent_moves(self) -> None:
        self.game.step(self.opponent.move(self.board, self.np_random))

    def _observation(self) -> dict[str, np.ndarray]:
        return {"board": observe(self.board, self.mark)}

    def _info(self) -> dict[str, Any]:
        board = self.board
        info: dict[str, Any] = {"action_mask": mask_of(board), "seat": self._seat}
        if self.oracle and not is_terminal(board):
            info["oracle_action"] = oracle_move(board)
        return info
