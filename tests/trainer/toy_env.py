"""A toy env with Minigrid's observation layout, for the wrapper's tests."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hintrl_schemas.domains.minigrid import ACTIONS


class ToyGrid(gym.Env[dict[str, Any], Any]):
    """Episodes of ``length`` steps; the observation counts the steps in its image.

    Its info has a mission and, like an env made with the oracle, the oracle's action:
    always ``forward``. Every episode is a success.
    """

    def __init__(self, length: int = 4) -> None:
        self.length = length
        self.observation_space = spaces.Dict(
            {
                "image": spaces.Box(0, 255, (7, 7, 3), dtype=np.uint8),
                "direction": spaces.Discrete(4),
            }
        )
        self.action_space = spaces.Discrete(len(ACTIONS))
        self.t = 0

    def _obs(self) -> dict[str, Any]:
        image = np.ones((7, 7, 3), dtype=np.uint8)
        image[0, 0, 0] = self.t
        return {"image": image, "direction": self.t % 4}

    def _info(self) -> dict[str, Any]:
        return {"mission": "go to the red ball", "oracle_action": ACTIONS.index("forward")}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        super().reset(seed=seed)
        self.t = 0
        return self._obs(), self._info()

    def step(self, action: int) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        self.t += 1
        done = self.t >= self.length
        info = self._info() | ({"is_success": True} if done else {})
        return self._obs(), float(done), done, False, info
