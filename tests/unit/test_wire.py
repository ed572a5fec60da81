"""The wire structs against the pydantic models they mirror (see hintrl_schemas.wire)."""

from __future__ import annotations

import json
from typing import Any

import msgspec
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import TypeAdapter, ValidationError

from hintrl_schemas import HintRequest, cache_key
from hintrl_schemas.domains import WireRequest
from hintrl_schemas.domains.tictactoe import winner
from hintrl_schemas.wire import canonical_raw

single = TypeAdapter(HintRequest)
CONTEXT: dict[str, Any] = {"model_id": "m", "template_version": "v1", "decoding": {}}

cells = st.tuples(st.integers(-1, 11), st.integers(-1, 6), st.integers(-1, 3)).map(list)
images = st.integers(2, 5).flatmap(
    lambda n: st.lists(st.lists(cells, min_size=n, max_size=n), min_size=n, max_size=n)
)
values = st.one_of(st.integers(-2, 5), st.booleans(), st.none(), st.text(max_size=3))
requests = st.fixed_dictionaries(
    {
        "domain": st.sampled_from(["minigrid", "minigrid", "chess"]),
        "state": st.fixed_dictionaries({"image": images, "direction": st.integers(-1, 4)}),
    },
    optional={
        "goal": st.one_of(st.text(max_size=20), values),
        "history": st.lists(st.sampled_from(["left", "forward", "done", "fly"]), max_size=4),
        "options": st.fixed_dictionaries(
            {},
            optional={
                "encoding": st.sampled_from(["ascii", "natural", "svg"]),
                "prompting": st.sampled_from(["cot", "zero_shot"]),
            },
        ),
        "deadline_ms": values,
        "extra": values,
    },
)
boards = st.lists(st.sampled_from(["", "X", "O", "x"]), min_size=8, max_size=10)


def _played(order: list[int], n: int) -> dict[str, Any]:
    """The position after the first moves of ``order`` (stopping before a game ends)."""
    board = [""] * 9
    for i, cell in enumerate(order[:n]):
        board[cell] = "XO"[i % 2]
        if winner(board) or "" not in board:
            board[cell] = ""
            break
    x, o = board.count("X"), board.count("O")
    legal = [k for k in range(9) if not board[k]]
    return {"board": board, "to_move": "X" if x == o else "O", "legal": legal}


games = st.builds(_played, st.permutations(list(range(9))), st.integers(0, 8))
tictactoe_requests = st.fixed_dictionaries(
    {
        "domain": st.sampled_from(["tictactoe", "tictactoe", "minigrid"]),
        "state": games
        | st.fixed_dictionaries(
            {
                "board": boards,
                "to_move": st.sampled_from(["X", "O", "-"]),
                "legal": st.lists(st.integers(-1, 9), max_size=9, unique=True).map(sorted),
            }
        ),
    },
    optional={
        "history": st.lists(st.sampled_from(["0", "4", "8", "9", "left"]), max_size=4),
        "options": st.fixed_dictionaries(
            {},
            optional={
                "encoding": st.sampled_from(["matrix_numeric", "vector_symbolic", "ascii"]),
                "available_actions": st.sampled_from([True, False, "no"]),
                "task_description": st.booleans(),
            },
        ),
        "deadline_ms": values,
    },
)
layouts = st.sampled_from([{}, {"indent": 2}, {"separators": (",", ":")}, {"indent": "\t"}])

# What the wire structs leave to full validation: Minigrid's raw image, TicTacToe's
# consistency of board, player and legal moves.
_DEEP_CHECKS = {("minigrid", "state", "image"): None, ("tictactoe", "state"): "value_error"}


def _deep_error(error: ValidationError) -> bool:
    def deep(e: Any) -> bool:
        return any(
            tuple(e["loc"][: len(loc)]) == loc and kind in (None, e["type"])
            for loc, kind in _DEEP_CHECKS.items()
        )

    return all(deep(e) for e in error.errors())


@settings(max_examples=600, deadline=None)
@given(requests | tictactoe_requests, layouts)
def test_the_wire_accepts_a_subset_and_keys_agree(request: dict[str, Any], layout: Any) -> None:
    text = json.dumps(request, **layout)
    try:
        model = single.validate_json(text)
    except ValidationError as exc:
        model_error: ValidationError | None = exc
    else:
        model_error = None
    try:
        wire = msgspec.json.decode(text, type=WireRequest)
    except msgspec.ValidationError:
        wire = None

    if model_error is None:
        assert wire is not None, "the fast path refused a valid request"
        assert cache_key(wire, **CONTEXT) == cache_key(model, **CONTEXT)
    elif wire is not None:
        # Only what the wire leaves to full validation may be wrong in what it accepted.
        assert _deep_error(model_error), model_error


json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**63), 2**63 - 1)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=4), inner),
    max_leaves=12,
)


@settings(max_examples=300, deadline=None)
@given(json_values, layouts, st.booleans())
def test_canonical_raw_is_the_canonical_json_of_any_document(
    value: Any, layout: Any, ascii_only: bool
) -> None:
    from hintrl_schemas.cache_key import canonical_json

    class Holder(msgspec.Struct):
        raw: msgspec.Raw

    holder = msgspec.json.decode(
        json.dumps({"raw": value}, ensure_ascii=ascii_only, **layout), type=Holder
    )
    canonical_raw(holder, "raw")
    assert bytes(holder.raw) == canonical_json(value)


def test_canonical_raw_keeps_the_white_space_inside_strings() -> None:
    class Holder(msgspec.Struct):
        raw: msgspec.Raw

    holder = msgspec.json.decode(b'{"raw": [ "a  b", {"y": 1, "x": "\\tc "} ]}', type=Holder)
    canonical_raw(holder, "raw")
    assert bytes(holder.raw) == b'["a  b",{"x":"\\tc ","y":1}]'
