"""Hand-picked bad input: each gets a 4xx in the error envelope, and the server goes on."""

from __future__ import annotations

import json
from typing import Any

import pytest

from hint_server.settings import Settings
from hintrl_schemas import DOMAINS
from tests.helpers import distinct_requests, minigrid_request

GOOD = minigrid_request()
TTT = json.loads(json.dumps(DOMAINS["tictactoe"].example))


def body(**changes: Any) -> bytes:
    return json.dumps({"requests": [{**GOOD, **changes}]}).encode()


def ttt(**changes: Any) -> bytes:
    return json.dumps({"requests": [{**TTT, **changes}]}).encode()


NESTED = b'{"requests": [' + b"[" * 5000 + b"]" * 5000 + b"]}"
CASES: dict[str, tuple[bytes, int, str | None]] = {
    # name: (body, status, the param the error names)
    "oversized body": (b'{"requests": [' + b" " * (5 * 2**20) + b"]}", 413, None),
    "deeply nested JSON": (NESTED, 422, None),
    "not JSON": (b"requests=1", 422, None),
    "empty body": (b"", 422, None),
    "JSON null": (b"null", 422, None),
    "top-level list": (b"[]", 422, None),
    "invalid UTF-8": (b'{"requests": [{"domain": "minigrid", "goal": "\xff\xfe"}]}', 422, None),
    "empty batch": (b'{"requests": []}', 422, "requests"),
    "requests not a list": (b'{"requests": "all of them"}', 422, "requests"),
    "a request not an object": (b'{"requests": [1]}', 422, "requests[0]"),
    "unknown domain": (body(domain="chess"), 422, "requests[0].domain"),
    "image of strings": (
        body(state={"image": [["a"] * 7] * 7, "direction": 0}),
        422,
        "requests[0].state.image[0][0]",
    ),
    "direction a float": (body(state={**GOOD["state"], "direction": 1.5}), 422, None),
    "direction huge": (body(state={**GOOD["state"], "direction": 10**40}), 422, None),
    "NaN deadline": (body().replace(b'"deadline_ms": 500', b'"deadline_ms": NaN'), 422, None),
    "infinite deadline": (
        body().replace(b'"deadline_ms": 500', b'"deadline_ms": Infinity'),
        422,
        None,
    ),
    "negative deadline": (body(deadline_ms=-1), 422, "requests[0].deadline_ms"),
    "huge history": (body(history=["left"] * 600_000), 413, None),
    "long history": (body(history=["left"] * 1_000), 422, "requests[0].history"),
    "unknown action in history": (body(history=["fly"]), 422, "requests[0].history[0]"),
    "huge goal": (body(goal="go to the red ball " * 1_000), 422, "requests[0].goal"),
    "goal not a string": (body(goal={"$gt": ""}), 422, "requests[0].goal"),
    "unknown option": (body(options={"encoding": "svg"}), 422, "requests[0].options.encoding"),
    "too many requests": (json.dumps({"requests": [GOOD] * 1_025}).encode(), 422, "requests"),
    "tictactoe: board of numbers": (
        ttt(state={**TTT["state"], "board": [0] * 9}),
        422,
        "requests[0].state.board[0]",
    ),
    "tictactoe: ten cells": (
        ttt(state={**TTT["state"], "board": [*TTT["state"]["board"], ""]}),
        422,
        "requests[0].state.board",
    ),
    "tictactoe: a finished game": (
        ttt(
            state={
                "board": ["X", "X", "X", "O", "O", "", "", "", ""],
                "to_move": "O",
                "legal": [5, 6, 7, 8],
            }
        ),
        422,
        "requests[0].state.board",
    ),
    "tictactoe: the wrong player": (
        ttt(state={**TTT["state"], "to_move": "O"}),
        422,
        "requests[0].state.to_move",
    ),
    "tictactoe: an occupied cell listed legal": (
        ttt(state={**TTT["state"], "legal": [0, 2, 3, 6, 7, 8]}),
        422,
        "requests[0].state.legal",
    ),
    "tictactoe: Minigrid's encoding": (
        ttt(options={"encoding": "ascii"}),
        422,
        "requests[0].options.encoding",
    ),
    "tictactoe: Minigrid's state": (ttt(state=GOOD["state"]), 422, None),
    "tictactoe: a cell past 8 in history": (ttt(history=["9"]), 422, "requests[0].history[0]"),
}


@pytest.mark.parametrize("name", list(CASES))
async def test_bad_input_gets_a_4xx_in_the_envelope(make_client: Any, name: str) -> None:
    content, status, param = CASES[name]
    assert b'"deadline_ms": 500' in body()  # the NaN cases edit this text
    async with make_client(Settings()) as client:
        routes = ("/v1/hints",) if name == "too many requests" else ("/v1/hints", "/v1/hint")
        for route in routes:
            single = content if route == "/v1/hints" else _as_single(content)
            response = await client.post(
                route, content=single, headers={"content-type": "application/json"}
            )
            assert 400 <= response.status_code < 500, (route, response.text)
            error = response.json()["error"]
            assert set(error) == {"type", "message", "param"}
            assert error["message"]
            if route == "/v1/hints":
                assert response.status_code == status, response.text
                if param is not None:
                    assert error["param"] == param, error
        # Nothing was lost: the next good request is answered.
        good = await client.post("/v1/hints", json={"requests": distinct_requests(2)})
    assert good.status_code == 200
    assert all(h["available"] for h in good.json()["hints"])


def _as_single(content: bytes) -> bytes:
    """The batch body's first request alone, for /v1/hint (or the body itself)."""
    try:
        parsed = json.loads(content)
        return json.dumps(parsed["requests"][0]).encode()
    except (ValueError, KeyError, IndexError, TypeError, RecursionError):
        return content
