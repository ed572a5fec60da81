"""REINFORCE's returns: a time limit is not the end of an episode."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces
from gymnasium.wrappers import TimeLimit
from stable_baselines3.common.torch_layers import CombinedExtractor
from stable_baselines3.common.vec_env import DummyVecEnv

from rl_trainer.algos.reinforce import Reinforce, ReinforceConfig


class Steady(gym.Env[dict[str, Any], Any]):
    """Reward 1 at every step, the same observation; ends itself after ``end_at`` steps,
    if given."""

    def __init__(self, end_at: int | None = None) -> None:
        self.observation_space = spaces.Dict({"x": spaces.Box(0.0, 1.0, (1,), np.float32)})
        self.action_space = spaces.Discrete(2)
        self.end_at = end_at
        self.t = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        super().reset(seed=seed)
        self.t = 0
        return {"x": np.ones(1, np.float32)}, {}

    def step(self, action: int) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        self.t += 1
        ended = self.end_at is not None and self.t >= self.end_at
        return {"x": np.ones(1, np.float32)}, 1.0, ended, False, {}


def value_loss(make: Any) -> float:
    """The first update's baseline loss, with the baseline held at 5 everywhere."""
    model = Reinforce(
        DummyVecEnv([make]),
        seed=0,
        features_extractor=CombinedExtractor,
        config=ReinforceConfig(learning_rate=0.0, gamma=0.5, n_steps=3),
    )
    with torch.no_grad():
        last = model.model.baseline[-1]
        assert isinstance(last, torch.nn.Linear)
        last.weight.zero_()
        last.bias.fill_(5.0)
    losses: list[float] = []
    model.learn(3, on_update=lambda m: losses.append(m["train/value_loss"]))
    return losses[0]


def test_a_truncated_tail_is_worth_the_baseline_s_value() -> None:
    # Cut by the time limit after 3 steps: returns 1 + 0.5 * 5 = 3.5, then 2.75, 2.375.
    truncated = value_loss(lambda: TimeLimit(Steady(), max_episode_steps=3))
    assert truncated == pytest.approx(((3.5 - 5) ** 2 + (2.75 - 5) ** 2 + (2.375 - 5) ** 2) / 3)


def test_a_terminated_tail_is_worth_nothing() -> None:
    # The episode ends itself after 3 steps: returns 1, 1.5, 1.75.
    ended = value_loss(lambda: Steady(end_at=3))
    assert ended == pytest.approx(((1 - 5) ** 2 + (1.5 - 5) ** 2 + (1.75 - 5) ** 2) / 3)
