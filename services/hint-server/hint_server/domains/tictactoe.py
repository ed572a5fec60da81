"""TicTacToe on the server: the prompt's wording, the board's four encodings, the allowed
cells, and the mock backend's rule (the heuristic: win, else block, else centre, else a
corner, else the first free cell).

Cells are numbered as the actions are: cell k is action k, and row r of the board holds
cells 3r, 3r+1 and 3r+2, so a model that reads the matrix and answers "8" means the bottom
right corner, which is action 8.

>>> from hintrl_schemas.domains.tictactoe import EXAMPLE_REQUEST
>>> request = TicTacToeHintRequest.model_validate(EXAMPLE_REQUEST)
>>> print(encode(request))  # the default encoding: the matrix, 1 for the player to move
1 -1 0
0 1 -1
0 0 0
You play X, and it is your move.
>>> mock_rule(request)  # X completes the diagonal 0-4-8
'8'
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from functools import cache
from typing import TYPE_CHECKING

from hint_server import svg
from hint_server.domains.base import ServerDomain
from hintrl_schemas.domains.tictactoe import (
    ACTIONS,
    CELLS,
    LINES,
    TicTacToeEncoding,
    TicTacToeHintRequest,
    TicTacToeState,
)

if TYPE_CHECKING:
    import numpy as np

_CENTRE = 4
_CORNERS = (0, 2, 6, 8)


def _other(player: str) -> str:
    return "O" if player == "X" else "X"


def _completing(state: TicTacToeState, player: str) -> int | None:
    """The first empty cell that gives ``player`` three in a line, or None."""
    for cell in state.legal:
        for line in LINES:
            if cell in line and all(state.board[k] == player for k in line if k != cell):
                return cell
    return None


def heuristic(state: TicTacToeState) -> int:
    """Win, else block, else the centre, else a corner, else the first free cell."""
    for player in (state.to_move, _other(state.to_move)):
        cell = _completing(state, player)
        if cell is not None:
            return cell
    for cell in (_CENTRE, *_CORNERS):
        if cell in state.legal:
            return cell
    return state.legal[0]


# Encodings -----------------------------------------------------------------------------------


def _markers(state: TicTacToeState, numeric: bool) -> list[str]:
    if not numeric:
        return [mark or "." for mark in state.board]
    me = state.to_move
    return ["0" if not mark else "1" if mark == me else "-1" for mark in state.board]


def encode(request: TicTacToeHintRequest) -> str:
    encoding = request.options.encoding
    numeric = encoding in (TicTacToeEncoding.vector_numeric, TicTacToeEncoding.matrix_numeric)
    cells = _markers(request.state, numeric)
    if encoding in (TicTacToeEncoding.vector_symbolic, TicTacToeEncoding.vector_numeric):
        board = "[" + ", ".join(cells) + "]"
    else:
        board = "\n".join(" ".join(cells[3 * r : 3 * r + 3]) for r in range(3))
    return f"{board}\nYou play {request.state.to_move}, and it is your move."


_LAYOUT = {
    "vector": (
        "The board is a list of its 9 cells, cell 0 first and cell 8 last: cells 0, 1, 2 are "
        "the top row, 3, 4, 5 the middle row, 6, 7, 8 the bottom row."
    ),
    "matrix": (
        "The board is 3 rows of 3 cells, top row first. Cells are numbered 0 to 8 row by row "
        "from the top left: the top row holds cells 0 1 2, the middle row 3 4 5, the bottom "
        "row 6 7 8."
    ),
}
_MARKERS = {
    "symbolic": "X and O are the players' marks; '.' is an empty cell.",
    "numeric": "1 is a mark of yours (the player to move), -1 a mark of your opponent, 0 an "
    "empty cell.",
}

_TASK = (
    "You advise a player of tic-tac-toe. Two players take turns marking an empty cell of a "
    "3×3 board, X first; whoever first has three marks in a row, a column or a diagonal "
    "wins, and a full board without that is a draw. Pick the best cell for the player to move."
)


# The prompt lab's picture ----------------------------------------------------------------

_TTT_CELL = 72
_TTT_MARKS = {"X": "#2f6fde", "O": "#d9480f"}


def draw(state: TicTacToeState) -> str:
    """The 3×3 board with each cell's number as the actions number them (row r holds cells
    3r, 3r+1, 3r+2), the marks, and the legal moves shaded."""
    s = _TTT_CELL
    margin = 2  # the outer lines' full width inside the picture
    width, height = 3 * s + 2 * margin, 3 * s + 2 * margin + svg.CAPTION
    legal = set(state.legal)
    root = svg.document(width, height, f"TicTacToe board, {state.to_move} to move")
    grid = ET.SubElement(root, "g", {"class": "grid", "transform": f"translate({margin} {margin})"})
    for k, mark in enumerate(state.board):
        row, column = divmod(k, 3)
        x0, y0 = column * s, row * s
        cell = ET.SubElement(
            grid,
            "g",
            {
                "class": "cell",
                "data-cell": str(k),
                "data-x": str(column),
                "data-y": str(row),
                "data-mark": mark,
                "data-legal": "true" if k in legal else "false",
            },
        )
        ET.SubElement(
            cell,
            "rect",
            {
                "x": f"{x0:g}",
                "y": f"{y0:g}",
                "width": f"{s:g}",
                "height": f"{s:g}",
                "fill": "#eef6ee" if k in legal else "#ffffff",
                "stroke": "#1d2330",
                "stroke-width": "2",
                "class": "ground",
            },
        )
        number = ET.SubElement(
            cell,
            "text",
            {
                "x": f"{x0 + 6:g}",
                "y": f"{y0 + 16:g}",
                "font-family": "sans-serif",
                "font-size": "13",
                "fill": "#6b7280",
                "class": "number",
            },
        )
        number.text = str(k)
        pad = s * 0.25
        if mark == "X":
            ET.SubElement(
                cell,
                "path",
                {
                    "d": f"M{x0 + pad:g} {y0 + pad:g} L{x0 + s - pad:g} {y0 + s - pad:g} "
                    f"M{x0 + s - pad:g} {y0 + pad:g} L{x0 + pad:g} {y0 + s - pad:g}",
                    "stroke": _TTT_MARKS["X"],
                    "stroke-width": "7",
                    "stroke-linecap": "round",
                    "class": "mark mark-x",
                },
            )
        elif mark == "O":
            ET.SubElement(
                cell,
                "circle",
                {
                    "cx": f"{x0 + s / 2:g}",
                    "cy": f"{y0 + s / 2:g}",
                    "r": f"{s / 2 - pad:g}",
                    "fill": "none",
                    "stroke": _TTT_MARKS["O"],
                    "stroke-width": "7",
                    "class": "mark mark-o",
                },
            )
        shown = mark or ("empty, legal" if k in legal else "empty")
        ET.SubElement(cell, "title").text = f"cell {k} (row {row}, column {column}): {shown}"
    svg.caption(
        root,
        width / 2,
        3 * s + 2 * margin + 16,
        f"{state.to_move} to move · legal: {', '.join(map(str, state.legal))}",
    )
    return svg.to_text(root)


class TicTacToeDomain(ServerDomain[TicTacToeHintRequest]):
    name = "tictactoe"
    rule_version = "2"
    # The trainer's hint wrapper records the agent's own actions, as in every domain: the
    # opponent's moves are on the board, not in the history.
    history_label = "Your recent moves (oldest first)"
    question_text = "Which cell should you mark?"

    def task(self, request: TicTacToeHintRequest) -> str | None:
        return _TASK if request.options.task_description else None

    def legend(self, request: TicTacToeHintRequest) -> str:
        layout, markers = request.options.encoding.value.split("_")
        return f"{_LAYOUT[layout]} {_MARKERS[markers]}"

    def encode(self, request: TicTacToeHintRequest) -> str:
        return encode(request)

    def goal(self, request: TicTacToeHintRequest) -> str:
        return request.goal or f"win as {request.state.to_move}, or else draw"

    def answer_format(self, request: TicTacToeHintRequest, answers: Sequence[str]) -> str:
        if request.options.available_actions:
            return f"one cell number from this list of legal moves: {', '.join(answers)}"
        return "one cell number from 0 to 8"

    def cot_steps(self, request: TicTacToeHintRequest) -> str:
        return (
            "can you complete three in a line now, must you block a line your opponent "
            "could complete, and which free cell is strongest otherwise"
        )

    def candidates(self, request: TicTacToeHintRequest) -> list[str]:
        # Without the legal moves listed every cell may be answered, and an occupied one
        # is an invalid move: that is what thesis Table 5.8 counts.
        if request.options.available_actions:
            return [str(cell) for cell in request.state.legal]
        return list(ACTIONS)

    def normalise(self, request: TicTacToeHintRequest, answer: str) -> str:
        text = super().normalise(request, answer).strip("()[]<>.")
        return text.removeprefix("cell").strip()

    def to_action(self, request: TicTacToeHintRequest, answer: str) -> str | None:
        cell = self.normalise(request, answer)
        if cell not in ACTIONS or int(cell) not in request.state.legal:
            return None
        return cell

    def mock_rule(self, request: TicTacToeHintRequest) -> str:
        return mock_rule(request)

    def examples(self) -> Sequence[TicTacToeHintRequest]:
        return _examples()

    def student_features(self, request: TicTacToeHintRequest) -> np.ndarray:
        """Each cell one-hot as mine, the opponent's or empty (so that one network serves
        both players)."""
        import numpy as np

        state = request.state
        out = np.zeros((CELLS, 3), dtype=np.float32)
        for cell, mark in enumerate(state.board):
            out[cell, 2 if not mark else 0 if mark == state.to_move else 1] = 1
        return out.ravel()

    def student_mask(self, request: TicTacToeHintRequest) -> list[bool]:
        legal = set(request.state.legal)
        return [cell in legal for cell in range(CELLS)]

    def picture(self, request: TicTacToeHintRequest) -> str:
        return draw(request.state)


def mock_rule(request: TicTacToeHintRequest) -> str:
    return str(heuristic(request.state))


def _request(board: str, history: list[str]) -> TicTacToeHintRequest:
    cells = ["" if c == "." else c for c in board]
    x, o = cells.count("X"), cells.count("O")
    state = {
        "board": cells,
        "to_move": "X" if x == o else "O",
        "legal": [k for k in range(CELLS) if not cells[k]],
    }
    return TicTacToeHintRequest.model_validate(
        {"domain": "tictactoe", "state": state, "history": history}
    )


@cache
def _examples() -> tuple[TicTacToeHintRequest, ...]:
    return (
        _request("X...O.X..", ["4"]),  # O must block the left column at 3
        _request("X........", []),  # O takes the centre
    )


DOMAIN = TicTacToeDomain()
