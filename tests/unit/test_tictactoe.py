"""TicTacToe's own rules: the state's validation, the mock's heuristic, the cell numbering of
every encoding, and the invalid occupied-cell answer (thesis Table 5.8)."""

from __future__ import annotations

import copy
import json
from typing import Any

import pytest
from pydantic import ValidationError

from hint_server.backends import BackendAnswer
from hint_server.domains.tictactoe import DOMAIN, heuristic, mock_rule
from hint_server.errors import validation_error
from hint_server.parsing import parse_answer
from hint_server.prompts import render
from hintrl_schemas import DOMAINS, HintBatchRequest
from hintrl_schemas.domains.tictactoe import (
    EXAMPLE_REQUEST,
    TicTacToeEncoding,
    TicTacToeHintRequest,
)

spec = DOMAINS["tictactoe"]


def board_request(board: str, **options: Any) -> TicTacToeHintRequest:
    """A request for ``board`` (9 characters, X, O or '.', in action order)."""
    cells = ["" if c == "." else c for c in board]
    to_move = "X" if cells.count("X") == cells.count("O") else "O"
    return TicTacToeHintRequest.model_validate(
        {
            "domain": "tictactoe",
            "state": {
                "board": cells,
                "to_move": to_move,
                "legal": [k for k, c in enumerate(cells) if not c],
            },
            "options": options,
        }
    )


def error_of(mutate: Any) -> tuple[str | None, str]:
    body = copy.deepcopy(EXAMPLE_REQUEST)
    mutate(body)
    with pytest.raises(ValidationError) as info:
        HintBatchRequest.model_validate({"requests": [body]})
    error = validation_error(info.value.errors())
    return error.param, error.message


@pytest.mark.parametrize(
    ("mutate", "param", "words"),
    [
        (lambda r: r["state"]["board"].pop(), "requests[0].state.board", "at least 9"),
        (
            lambda r: r["state"]["board"].__setitem__(2, "Z"),
            "requests[0].state.board[2]",
            "'X'",
        ),
        (
            lambda r: r["state"]["board"].__setitem__(2, "O"),
            "requests[0].state.board",
            "2 X and 3 O",
        ),
        (
            lambda r: r["state"].update(
                board=["X", "X", "X", "O", "O", "", "", "", ""],
                to_move="O",
                legal=[5, 6, 7, 8],
            ),
            "requests[0].state.board",
            "X has already won",
        ),
        (
            lambda r: r["state"].update(
                board=["X", "O", "X", "X", "O", "O", "O", "X", "X"], to_move="O", legal=[]
            ),
            "requests[0].state.board",
            "the game is over",
        ),
        (
            lambda r: r["state"].__setitem__("to_move", "O"),
            "requests[0].state.to_move",
            "X is to move",
        ),
        (
            lambda r: r["state"].__setitem__("legal", [2, 3, 6, 7]),
            "requests[0].state.legal",
            "the empty cells, [2, 3, 6, 7, 8]",
        ),
        (
            lambda r: r["state"].__setitem__("legal", [1, 2, 3, 6, 7, 8]),
            "requests[0].state.legal",
            "the empty cells",
        ),
        (lambda r: r.__setitem__("history", ["9"]), "requests[0].history[0]", "'8'"),
        (
            lambda r: r["options"].__setitem__("encoding", "ascii"),
            "requests[0].options.encoding",
            "'vector_symbolic'",
        ),
        (
            lambda r: r["options"].__setitem__("abstraction", "subgoal"),
            "requests[0].options.abstraction",
            "'primitive'",
        ),
        (
            lambda r: r["options"].__setitem__("available_actions", "maybe"),
            "requests[0].options.available_actions",
            "boolean",
        ),
    ],
)
def test_an_inconsistent_or_finished_game_is_a_422_naming_the_field(
    mutate: Any, param: str, words: str
) -> None:
    got_param, message = error_of(mutate)
    assert got_param == param
    assert words in message


@pytest.mark.parametrize(
    ("board", "move", "why"),
    [
        ("XO.XO....", "6", "X wins down the left column"),
        ("XX.OO....", "2", "X, to move, wins before blocking O at 5"),
        ("XX..O....", "2", "O blocks the top row"),
        ("X........", "4", "the centre"),
        ("....X....", "0", "a corner"),
        ("XOXXOOO.X", "7", "the only free cell"),
        ("OX.XO.X..", "8", "O, to move, completes the diagonal 0-4-8"),
    ],
)
def test_the_mock_plays_the_heuristic(board: str, move: str, why: str) -> None:
    request = board_request(board)
    assert mock_rule(request) == move, why
    assert str(heuristic(request.state)) == move


def test_the_heuristic_falls_back_to_the_first_free_cell() -> None:
    # Centre and corners taken, no line to complete or block: the first free cell, an edge.
    request = board_request("X.OOXXX.O")
    assert request.state.legal == [1, 7]
    assert mock_rule(request) == "1"


@pytest.mark.parametrize("encoding", list(TicTacToeEncoding))
def test_every_encoding_numbers_cells_as_the_actions_do(encoding: TicTacToeEncoding) -> None:
    # X at cell 5 (middle row, right), O at cell 6 (bottom row, left): X to move.
    request = board_request(".....XO..", encoding=encoding)
    text = render(spec, request).text
    state = text.split("State:\n")[1].split("\nYou play")[0]
    numeric = "numeric" in encoding
    me, them, empty = ("1", "-1", "0") if numeric else ("X", "O", ".")
    if encoding.value.startswith("matrix"):
        rows = [row.split() for row in state.splitlines()]
        assert len(rows) == 3
        cells = [cell for row in rows for cell in row]
        assert rows[1][2] == me  # row 1, column 2 is cell 5
        assert rows[2][0] == them
        assert "the top row holds cells 0 1 2" in text
    else:
        cells = state.strip("[]").split(", ")
        assert "cell 0 first and cell 8 last" in text
    assert cells[5] == me
    assert cells[6] == them
    assert [c for k, c in enumerate(cells) if k not in (5, 6)] == [empty] * 7
    assert "You play X" in text
    if numeric:
        assert "1 is a mark of yours" in text


def test_the_options_switch_the_task_and_the_listed_moves() -> None:
    request = board_request("X...O....")
    full = render(spec, request)
    assert full.text.startswith("You advise a player of tic-tac-toe")
    assert "legal moves: 1, 2, 3, 5, 6, 7, 8" in full.text
    assert full.allowed_answers == ("1", "2", "3", "5", "6", "7", "8")
    bare = render(spec, board_request("X...O....", task_description=False))
    assert "tic-tac-toe" not in bare.text
    assert "cells are numbered 0 to 8" in bare.text.lower()  # the legend stays
    unlisted = render(spec, board_request("X...O....", available_actions=False))
    assert unlisted.allowed_answers == spec.actions
    assert "legal moves" not in unlisted.text
    assert "one cell number from 0 to 8" in unlisted.text


def test_an_occupied_cell_is_an_allowed_but_invalid_answer_without_the_listed_moves() -> None:
    unlisted = board_request("X...O....", available_actions=False)
    assert "0" in DOMAIN.candidates(unlisted)
    assert parse_answer(spec, unlisted, BackendAnswer("0")) is None  # X is there
    assert parse_answer(spec, unlisted, BackendAnswer("Answer: cell 8")).action == 8  # type: ignore[union-attr]
    listed = board_request("X...O....")
    assert "0" not in DOMAIN.candidates(listed)
    assert parse_answer(spec, listed, BackendAnswer("0")) is None
    assert parse_answer(spec, listed, BackendAnswer("[3]")).action_name == "3"  # type: ignore[union-attr]


@pytest.mark.parametrize("text", ["9", "-1", "4.5", "the centre", "4, 5", "cell"])
def test_anything_but_one_cell_is_not_a_move(text: str) -> None:
    assert parse_answer(spec, board_request("X........"), BackendAnswer(text)) is None


def test_the_example_files_are_valid_requests() -> None:
    from pathlib import Path

    examples = Path(__file__).parents[2] / "examples"
    one = json.loads((examples / "tictactoe_hint.json").read_text())
    assert one == json.loads(json.dumps(EXAMPLE_REQUEST))
    batch = HintBatchRequest.model_validate_json((examples / "tictactoe_hints.json").read_text())
    assert all(r.domain == "tictactoe" for r in batch.requests)
