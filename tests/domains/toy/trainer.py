"""The walk on the trainer's side: its env, its oracle, its wire state and its features."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rl_trainer.domains.base import EnvSettings, OracleInfo, TrainerDomain
from tests.domains.toy.schemas import ACTIONS, CELLS, NAME

ENV_ID = "Walk-v0"


@dataclass(frozen=True)
class WalkOptions:
    """The walk's one option (``--walk-limit`` on the command line)."""

    walk_limit: int = 12
    """Steps before an episode is cut short."""


class WalkEnv(gym.Env[dict[str, Any], np.int64]):
    def __init__(self, limit: int) -> None:
        self.limit = limit
        self.observation_space: spaces.Space[dict[str, Any]] = spaces.Dict(
            {"cells": spaces.Box(0.0, 1.0, (2, CELLS))}
        )
        self.action_space: spaces.Space[np.int64] = spaces.Discrete(len(ACTIONS))
        self.position = self.goal = self.steps = 0

    def _obs(self) -> dict[str, Any]:
        cells = np.zeros((2, CELLS), dtype=np.float32)
        cells[0, self.position] = cells[1, self.goal] = 1.0
        return {"cells": cells}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        super().reset(seed=seed)
        self.position, self.goal = (int(c) for c in self.np_random.permutation(CELLS)[:2])
        self.steps = 0
        return self._obs(), {}

    def step(self, action: np.int64) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        self.position = int(np.clip(self.position + (1 if action == 1 else -1), 0, CELLS - 1))
        self.steps += 1
        terminated = self.position == self.goal
        truncated = not terminated and self.steps >= self.limit
        info: dict[str, Any] = {"is_success": terminated} if terminated or truncated else {}
        return self._obs(), float(terminated), terminated, truncated, info


class TowardTheGoal:
    def __init__(self, env: gym.Env[Any, Any]) -> None:
        self.env: WalkEnv = env.unwrapped  # type: ignore[assignment]

    def reset(self) -> int:
        return self.step(0)

    def step(self, action_taken: int) -> int:
        return 0 if self.env.goal < self.env.position else 1


def env_factory(settings: EnvSettings) -> gym.Env[Any, Any]:
    options = settings.options or WalkOptions()
    env: gym.Env[Any, Any] = WalkEnv(options.walk_limit)
    return OracleInfo(env, TowardTheGoal) if settings.oracle else env


def state_of(obs: Mapping[str, np.ndarray], i: int) -> dict[str, Any]:
    cells = obs["cells"][i]
    return {"position": int(cells[0].argmax()), "goal": int(cells[1].argmax())}


def features_extractor() -> type[Any]:
    from stable_baselines3.common.torch_layers import CombinedExtractor

    return CombinedExtractor


DOMAIN = TrainerDomain(
    name=NAME,
    actions=ACTIONS,
    default_env=ENV_ID,
    owns_env=lambda env_id: env_id == ENV_ID,
    env_factory=env_factory,
    state_of=state_of,
    goal_of=lambda info: "",
    features_extractor=features_extractor,
    env_options=WalkOptions,
)
