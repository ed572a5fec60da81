"""Self-play on TicTacToe: the frozen copies of the masked DQN and of MaskablePPO play legal
moves, and the refresh pushes a new copy into every env every N games."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

from rl_trainer.algos.masked_dqn import DQNConfig, GreedyPolicy, MaskedDQN
from rl_trainer.algos.self_play import FrozenSB3Policy, SelfPlayRefresh, frozen_copy
from rl_trainer.domains.tictactoe.env import SelfPlayOpponent, TicTacToeEnv

# These networks are tiny (tests/trainer/conftest.py).
pytestmark = pytest.mark.usefixtures("one_torch_thread")


def self_play_venv(n: int = 2) -> VecMonitor:
    venv = DummyVecEnv([lambda: TicTacToeEnv("self")] * n)
    venv.seed(0)
    return VecMonitor(venv)


def opponents(venv: VecMonitor) -> list[SelfPlayOpponent]:
    out = []
    for env in venv.unwrapped.envs:  # type: ignore[attr-defined]
        assert isinstance(env.opponent, SelfPlayOpponent)
        out.append(env.opponent)
    return out


def test_the_refresh_pushes_the_agent_at_the_start_and_every_n_games() -> None:
    venv = self_play_venv()
    agent = MaskedDQN(venv, seed=0, config=DQNConfig(learning_starts=32, batch_size=16))
    refresh = SelfPlayRefresh(venv, agent, every=10)
    refresh.on_step([])
    first = [o.policy for o in opponents(venv)]
    assert all(p is not None for p in first)
    agent.learn(300, on_step=lambda frames, infos: refresh.on_step(infos))
    assert refresh.games > 30
    # one push at the start, then one per 10 games (two envs may both finish on one step)
    assert 1 + refresh.games // 11 <= refresh.pushes <= 1 + refresh.games // 10
    latest = [o.policy for o in opponents(venv)]
    assert all(p is not q for p, q in zip(latest, first, strict=True))
    # The copy is frozen: it keeps its values while the agent learns on.
    copy = frozen_copy(agent)
    assert isinstance(copy.__self__, GreedyPolicy)  # type: ignore[attr-defined]
    board = {"board": TicTacToeEnv().reset(seed=0)[0]["board"]}
    before = copy.__self__.q_values(board)  # type: ignore[attr-defined]
    agent.learn(agent.num_timesteps + 100)
    assert np.array_equal(before, copy.__self__.q_values(board))  # type: ignore[attr-defined]


def test_maskable_ppo_copies_play_only_legal_moves() -> None:
    from sb3_contrib import MaskablePPO

    venv = self_play_venv()
    model = MaskablePPO("MultiInputPolicy", venv, n_steps=32, batch_size=32, seed=0, device="cpu")
    copy = frozen_copy(model)
    assert isinstance(copy, FrozenSB3Policy)
    assert copy.masked
    board = TicTacToeEnv().reset(seed=0)[0]["board"]
    for legal in ([3], [0, 8], [5, 6, 7]):
        mask = np.zeros(9, dtype=bool)
        mask[legal] = True
        assert copy({"board": board}, mask) in legal
    venv.env_method("set_opponent_policy", copy)
    model.learn(64)  # the envs raise if the copy ever plays an illegal move
