"""The BabyAI bot as the oracle: when it fails, it says so instead of answering ``done``."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from hintrl_schemas import UnavailableReason
from hintrl_schemas.domains.minigrid import ACTIONS
from rl_trainer.core.hint_sources import NoisyOracleHints, OracleHints
from rl_trainer.core.wrappers import HintObservation
from rl_trainer.domains.minigrid import make_env


@pytest.fixture
def broken_bot(monkeypatch: pytest.MonkeyPatch) -> None:
    from minigrid.utils import baby_ai_bot

    def replan(self: object, action_taken: int | None = None) -> int:
        raise RuntimeError("the bot lost its plan")

    monkeypatch.setattr(baby_ai_bot.BabyAIBot, "replan", replan)


@pytest.mark.usefixtures("broken_bot")
def test_a_failing_bot_has_no_action_rather_than_a_confident_done() -> None:
    env = make_env("BabyAI-GoToObj-v0", oracle=True)
    _, info = env.reset(seed=0)
    assert info["oracle_action"] is None
    _, _, _, _, info = env.step(ACTIONS.index("left"))
    assert info["oracle_action"] is None


@pytest.mark.usefixtures("broken_bot")
@pytest.mark.parametrize("source", ["oracle", "noisy"])
def test_the_oracle_sources_show_the_neutral_hint_and_count_why(source: str) -> None:
    provider = OracleHints(ACTIONS) if source == "oracle" else NoisyOracleHints(ACTIONS, 1.0, 0)
    venv = HintObservation(
        DummyVecEnv([lambda: make_env("BabyAI-GoToObj-v0", oracle=True)] * 2), provider
    )
    obs = venv.reset()
    assert isinstance(obs, dict)
    assert obs["hint_available"].tolist() == [[0.0], [0.0]]
    assert obs["hint"].sum() == 0
    venv.step(np.zeros(2, dtype=np.int64))
    assert venv.unavailable == {UnavailableReason.backend_error.value: 4}
