"""What a TicTacToe hint request's history holds, from the trainer's wrapper to the prompt:
the agent's own moves, and the prompt says so."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv

from hint_server.prompts import render
from hintrl_schemas import DOMAINS, Hint, HintSource
from hintrl_schemas.domains.tictactoe import TicTacToeHintRequest
from rl_trainer.core.hint_sources import HintQuery
from rl_trainer.core.wrappers import HintObservation
from rl_trainer.domains import get_domain
from rl_trainer.domains.base import wire_request
from rl_trainer.domains.tictactoe.env import Board, TicTacToeEnv


class Scripted:
    """An opponent that plays the given cells in turn."""

    def __init__(self, cells: Sequence[int]) -> None:
        self.cells = list(cells)

    def move(self, board: Board, rng: np.random.Generator) -> int:
        return self.cells.pop(0)


class Recording:
    needs_oracle = False

    def __init__(self) -> None:
        self.queries: list[HintQuery] = []

    def hints(self, queries: Sequence[HintQuery]) -> list[Hint]:
        self.queries.extend(queries)
        return [Hint(action=q.legal(9)[0], available=True, source=HintSource.mock) for q in queries]


def test_the_history_is_the_agent_s_own_moves_and_the_prompt_says_so() -> None:
    env = TicTacToeEnv("random", seat="first")
    env.opponent = Scripted([7, 5])
    provider = Recording()
    venv = HintObservation(
        DummyVecEnv([lambda: env]), provider, history=4, domain=get_domain("tictactoe")
    )
    venv.reset()
    for cell in (0, 1):  # X0, O7, X1, O5
        venv.step(np.array([cell]))
    query = provider.queries[-1]
    assert query.history == ("0", "1")
    request = TicTacToeHintRequest.model_validate(
        wire_request(query.domain, query.state, query.goal, history=query.history)
    )
    prompt = render(DOMAINS["tictactoe"], request)
    assert "Your recent moves (oldest first): 0, 1" in prompt.suffix
    assert "both players" not in prompt.prefix + prompt.suffix
