"""TicTacToe on the trainer's side: one seat of PettingZoo's ``tictactoe_v3`` against a chosen
opponent (``rl_trainer.domains.tictactoe.env``), its perfect oracle, the wire state of an
observation, and the policy's features. Actions are the cells "0".."8" in PettingZoo's
order (``squares[k]``), and so is the board on the wire.

>>> env = DOMAIN.make_env(oracle=True, options=TicTacToeOptions("heuristic", seat="second"))
>>> obs, info = env.reset(seed=0)
>>> state = state_of({"board": obs["board"][None]}, 0)
>>> info["oracle_action"], state["board"][3:6], state["to_move"], state["legal"][:4]
(0, ['', 'X', ''], 'O', [0, 1, 2, 3])
>>> DOMAIN.owns_env("tictactoe_v3"), DOMAIN.owns_env("BabyAI-GoToObj-v0")
(True, False)
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from hintrl_schemas.domains.tictactoe import ACTIONS
from rl_trainer.domains.base import EnvSettings, TrainerDomain
from rl_trainer.domains.tictactoe.env import (
    EMPTY,
    OpponentName,
    Seat,
    TicTacToeEnv,
    X,
    board_of,
    legal_moves,
    to_move,
)

if TYPE_CHECKING:
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

ENV_ID = "tictactoe_v3"
MARKS = {EMPTY: "", X: "X"}


@dataclass(frozen=True)
class TicTacToeOptions:
    """The env options a run may set (``TrainArgs`` fields of the same names)."""

    opponent: OpponentName = "random"
    """random, heuristic (win, block, centre, corner), minimax (perfect) or self (a frozen
    copy of the agent, refreshed every --self-play-every games)."""
    seat: Seat = "random"
    """The agent's seat: first (X), second (O), or drawn at every reset."""


@dataclass(frozen=True)
class TicTacToeEvalOptions:
    """hint-eval's options for TicTacToe (``EvalArgs`` fields of the same names)."""

    opponents: tuple[str, ...] = ("random", "heuristic")
    """The opponents whose games give the states, one game per seed each."""
    available_actions: tuple[bool, ...] = (True, False)
    """List the legal moves in the prompt, or not (then occupied cells can be answered:
    Table 5.8's invalid moves)."""
    dqn_path: Path | None = None
    """A saved masked DQN (``GreedyPolicy.save``) as the second reference; unset: train one
    and save it as ``--out``/dqn.pt."""
    dqn_frames: int = 20_000
    """Frames of training against the random opponent when no --dqn-path."""
    dqn_seed: int = 0
    """The seed of that training."""


def env_factory(settings: EnvSettings) -> gym.Env[Any, Any]:
    options = settings.options or TicTacToeOptions()
    return TicTacToeEnv(options.opponent, seat=options.seat, oracle=settings.oracle)


def owns_env(env_id: str) -> bool:
    return env_id in (ENV_ID, "tictactoe")


def _mark(cell: int) -> str:
    return MARKS.get(cell, "O")


def state_of(obs: Mapping[str, np.ndarray], i: int) -> dict[str, Any]:
    """Env ``i``'s wire state: the board in action order ("X", "O" or "" per cell), the
    player to move (the agent: its mark follows from the counts) and the legal moves."""
    board = board_of(obs["board"][i])
    return {
        "board": [_mark(c) for c in board],
        "to_move": _mark(to_move(board)),
        "legal": list(legal_moves(board)),
    }


def goal_of(info: Mapping[str, Any]) -> str:
    return ""


def features_extractor() -> type[BaseFeaturesExtractor]:
    """SB3's ``CombinedExtractor``: the 36 board values and the hint keys flattened, a
    Discrete hint index one-hot (SB3's ``preprocess_obs``)."""
    from stable_baselines3.common.torch_layers import CombinedExtractor

    return CombinedExtractor


DOMAIN = TrainerDomain(
    name="tictactoe",
    actions=ACTIONS,
    default_env=ENV_ID,
    owns_env=owns_env,
    env_factory=env_factory,
    state_of=state_of,
    goal_of=goal_of,
    features_extractor=features_extractor,
    env_options=TicTacToeOptions,
    has_action_masks=True,
    evaluator="rl_trainer.domains.tictactoe.evaluate:run_tictactoe",
    results_section=(
        "TicTacToe (thesis section 5.3.1)",
        "The thesis reports no table here, only that hints help little: DQN with masking "
        "learns competent play without them, the horizon is a few moves, and the ceiling is "
        "high (its Figure 5.7: one-hot and index encodings of the hint give similar curves "
        "and final returns; very frequent hints can interfere). An agent makes at most 5 "
        "moves a game, so a cadence of 5 or more hints only a game's first move, where the "
        "mock's rule (the heuristic: centre, else a corner) plays the oracle's move.",
    ),
    eval_options=TicTacToeEvalOptions,
)
