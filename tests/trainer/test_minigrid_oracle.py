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


def episodes(sample: float, n: int = 60) -> list[list[tuple[object, int | None]]]:
    """``n`` episodes of random actions (the same actions for every sample): each step's
    observation and the oracle action its info carries (None when it carries none)."""
    from rl_trainer.domains import get_domain

    env = get_domain("minigrid").make_env("BabyAI-GoToObj-v0", oracle=True, oracle_sample=sample)
    actions = np.random.default_rng(1)
    out: list[list[tuple[object, int | None]]] = []
    obs, info = env.reset(seed=7)
    for _ in range(n):
        steps = [(obs["image"].tobytes(), info.get("oracle_action", -1))]
        while True:
            obs, _, terminated, truncated, info = env.step(int(actions.integers(3)))
            if terminated or truncated:
                break
            steps.append((obs["image"].tobytes(), info.get("oracle_action", -1)))
        out.append(steps)
        obs, info = env.reset()
    return out


@pytest.mark.slow
def test_hint_quality_needs_the_bot_in_a_sample_of_whole_episodes_with_the_same_actions() -> None:
    every = episodes(1.0)
    sampled = episodes(0.3)
    carried = [all(a != -1 for _, a in e) for e in sampled]
    # Each episode carries the bot's action at every step or at none.
    assert all(c or all(a == -1 for _, a in e) for c, e in zip(carried, sampled, strict=True))
    assert 0.1 <= sum(carried) / len(carried) <= 0.5
    # The levels are the same (the draws do not use the env's generator), and where an
    # episode carries the bot, its actions are the bot's without sampling.
    assert [[o for o, _ in e] for e in sampled] == [[o for o, _ in e] for e in every]
    for c, e, full in zip(carried, sampled, every, strict=True):
        if c:
            assert e == full
    assert episodes(0.3) == sampled  # seeded by the reset's seed
