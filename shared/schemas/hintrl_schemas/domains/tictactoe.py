"""TicTacToe (thesis section 5.3.1): the board as PettingZoo's ``tictactoe_v3`` numbers it.

Action k marks cell k, which is ``squares[k]``; PettingZoo's observation is
``squares.reshape(3, 3)``, so row r holds cells 3r, 3r+1 and 3r+2. On the wire the state is
the board in action order (``"X"``, ``"O"`` or ``""`` per cell), the player to move and the
legal moves. A request must describe a game in progress: the marks' counts fit the player to
move, the legal moves are exactly the empty cells, and nobody has won yet.

>>> request = TicTacToeHintRequest.model_validate(EXAMPLE_REQUEST)
>>> request.state.to_move, request.state.legal
('X', [2, 3, 6, 7, 8])
>>> winner(["X", "X", "X", "O", "O", "", "", "", ""])
'X'
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import StrEnum
from types import MappingProxyType
from typing import Annotated, Any, Final, Literal

from msgspec import Meta, Struct
from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator

from hintrl_schemas.base import MAX_HISTORY, HintRequestBase, OptionsBase, Prompting
from hintrl_schemas.domains.base import DomainSpec
from hintrl_schemas.wire import WireRequestBase

CELLS = 9
ACTIONS: tuple[str, ...] = tuple(str(k) for k in range(CELLS))
"""The cell indices as strings: action k marks cell k."""

LINES: tuple[tuple[int, int, int], ...] = (
    (0, 1, 2),
    (3, 4, 5),
    (6, 7, 8),
    (0, 3, 6),
    (1, 4, 7),
    (2, 5, 8),
    (0, 4, 8),
    (2, 4, 6),
)

Mark = Literal["", "X", "O"]
Player = Literal["X", "O"]
Move = Literal["0", "1", "2", "3", "4", "5", "6", "7", "8"]


class TicTacToeEncoding(StrEnum):
    """The board as a 1D vector or a 2D matrix, with symbolic (X/O/.) or numeric markers
    (1 the player to move, -1 the opponent, 0 empty): thesis section 5.3.1."""

    vector_symbolic = "vector_symbolic"
    vector_numeric = "vector_numeric"
    matrix_symbolic = "matrix_symbolic"
    matrix_numeric = "matrix_numeric"


class TicTacToeAbstraction(StrEnum):
    primitive = "primitive"
    """The cell index."""


DEFAULT_OPTIONS: Final[MappingProxyType[str, Any]] = MappingProxyType(
    {
        "encoding": "matrix_numeric",
        "prompting": "zero_shot",
        "abstraction": "primitive",
        "task_description": True,
        "available_actions": True,
    }
)
"""The options a request gets for each one it leaves out, as a client writes them: set here
and nowhere else (the pydantic model, the wire struct and the trainer read them)."""


class TicTacToeOptions(OptionsBase):
    encoding: TicTacToeEncoding = TicTacToeEncoding(DEFAULT_OPTIONS["encoding"])
    prompting: Prompting = Prompting(DEFAULT_OPTIONS["prompting"])
    abstraction: TicTacToeAbstraction = TicTacToeAbstraction(DEFAULT_OPTIONS["abstraction"])
    # strict: pydantic would read "no" as false; a typo is a 422, as on the wire.
    task_description: bool = Field(
        default=bool(DEFAULT_OPTIONS["task_description"]),
        strict=True,
        description="Open the prompt with the game's rules and the agent's role.",
    )
    available_actions: bool = Field(
        default=bool(DEFAULT_OPTIONS["available_actions"]),
        strict=True,
        description=(
            "List the legal moves as the allowed answers. Without them every cell is an "
            "allowed answer, and an occupied one is an invalid move (thesis Table 5.8)."
        ),
    )


class TicTacToeWireOptions(Struct, frozen=True, forbid_unknown_fields=True):
    encoding: TicTacToeEncoding = TicTacToeEncoding(DEFAULT_OPTIONS["encoding"])
    prompting: Prompting = Prompting(DEFAULT_OPTIONS["prompting"])
    abstraction: TicTacToeAbstraction = TicTacToeAbstraction(DEFAULT_OPTIONS["abstraction"])
    task_description: bool = bool(DEFAULT_OPTIONS["task_description"])
    available_actions: bool = bool(DEFAULT_OPTIONS["available_actions"])


def winner(board: Sequence[str]) -> str | None:
    """The mark with three in a line, or None."""
    for a, b, c in LINES:
        if board[a] and board[a] == board[b] == board[c]:
            return board[a]
    return None


def empty_cells(board: Sequence[str]) -> list[int]:
    return [k for k in range(CELLS) if not board[k]]


class TicTacToeState(BaseModel):
    """A game in progress, in action order."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    board: Annotated[list[Mark], Field(min_length=CELLS, max_length=CELLS)] = Field(
        description='Cell k (action k, PettingZoo\'s squares[k]): "X", "O" or "" (empty). '
        "Row r of the 3×3 board holds cells 3r, 3r+1, 3r+2."
    )
    to_move: Player = Field(description="Whose move it is: X moves first.")
    legal: Annotated[list[Annotated[int, Field(ge=0, le=8, strict=True)]], Field(max_length=9)] = (
        Field(description="The legal moves (the empty cells), ascending.")
    )

    @field_validator("board")
    @classmethod
    def _a_game_in_progress(cls, board: list[str]) -> list[str]:
        x, o = board.count("X"), board.count("O")
        if x - o not in (0, 1):
            raise ValueError(f"{x} X and {o} O: X moves first and the players alternate")
        if (line := winner(board)) is not None:
            raise ValueError(f"{line} has already won: the game is over")
        if x + o == CELLS:
            raise ValueError("the board is full: the game is over")
        return board

    @field_validator("to_move")
    @classmethod
    def _whose_turn(cls, to_move: str, info: ValidationInfo) -> str:
        board = info.data.get("board")
        if board is not None:
            expected = "X" if board.count("X") == board.count("O") else "O"
            if to_move != expected:
                raise ValueError(f"{expected} is to move on this board, not {to_move}")
        return to_move

    @field_validator("legal")
    @classmethod
    def _the_empty_cells(cls, legal: list[int], info: ValidationInfo) -> list[int]:
        board = info.data.get("board")
        if board is not None and legal != empty_cells(board):
            raise ValueError(f"the legal moves are the empty cells, {empty_cells(board)}")
        return legal


class TicTacToeHintRequest(HintRequestBase):
    domain: Literal["tictactoe"]
    options: TicTacToeOptions = Field(default_factory=TicTacToeOptions)
    state: TicTacToeState
    history: Annotated[list[Move], Field(max_length=MAX_HISTORY)] = Field(
        default_factory=list,
        description="The player to move's own last moves (cells), oldest first.",
    )


class TicTacToeWireState(Struct, frozen=True, forbid_unknown_fields=True):
    """``TicTacToeState``'s fields; their consistency is checked by pydantic on a miss."""

    board: Annotated[list[Mark], Meta(min_length=CELLS, max_length=CELLS)]
    to_move: Player
    legal: Annotated[list[Annotated[int, Meta(ge=0, le=8)]], Meta(max_length=9)]


class TicTacToeWireRequest(WireRequestBase, frozen=True, tag="tictactoe"):
    state: TicTacToeWireState
    options: TicTacToeWireOptions = TicTacToeWireOptions()
    history: Annotated[list[Move], Meta(max_length=MAX_HISTORY)] = []  # noqa: RUF012 - msgspec copies it


EXAMPLE_REQUEST: Final[dict[str, Any]] = {
    # X in the centre and the top-left corner, O on two edges: X wins at cell 8.
    "domain": "tictactoe",
    "state": {
        "board": ["X", "O", "", "", "X", "O", "", "", ""],
        "to_move": "X",
        "legal": [2, 3, 6, 7, 8],
    },
    "history": ["4", "0"],  # the player to move's own moves, as the trainer sends them
    "options": dict(DEFAULT_OPTIONS),
    "deadline_ms": 500,
}

SPEC = DomainSpec(
    name="tictactoe",
    actions=ACTIONS,
    request_model=TicTacToeHintRequest,
    wire_model=TicTacToeWireRequest,
    options_model=TicTacToeOptions,
    example=EXAMPLE_REQUEST,
)
