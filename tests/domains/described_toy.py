"""A toy env with no text in it, and the user's code that makes it a text env (the text
domain's ``--text-describer``, ``--text-actions`` and ``--text-oracle``), good and bad; and
the least such code for a Minigrid env.

A corridor of ``LENGTH`` cells: the observation is the cell's number, the actions
``Discrete(3)`` (0 west, 1 wait, 2 east), the episode won at the east end. Its info says
neither success (the reward does) nor a command, only its own expert's action (always east).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

LENGTH = 4
GOAL = "Walk east to the end of the corridor."
EAST = 2

COMMANDS = ["walk west", "wait", "walk east"]
"""Command i plays action i."""
BY_NAME = {"go east": 2, "go west": 0, "stay": 1}
"""In another order than the actions."""
TOO_MANY = ["walk west", "wait", "walk east", "jump"]
"""``jump`` would play action 3, which the env does not have."""
NOT_A_FUNCTION = 3
ORACLE_CALLS: list[tuple[str, tuple[str, ...], str]] = []
"""What ``stand_still`` was given: (description, commands, info's goal)."""


class Corridor(gym.Env[np.ndarray, np.int64]):
    def __init__(self) -> None:
        self.observation_space = spaces.Box(0, LENGTH - 1, (1,), dtype=np.int64)
        self.action_space = spaces.Discrete(3)
        self.cell = 0
        self.played: list[int] = []
        """Every action the env was given, for the tests."""

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.cell = 0
        return np.array([self.cell]), {"oracle_action": EAST}

    def step(self, action: np.int64) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        assert self.action_space.contains(action), action
        self.played.append(int(action))
        self.cell = min(max(self.cell + int(action) - 1, 0), LENGTH - 1)
        won = self.cell == LENGTH - 1
        return np.array([self.cell]), float(won), won, False, {"oracle_action": EAST}


def make_env() -> Corridor:
    return Corridor()


def describe(obs: np.ndarray, info: Mapping[str, Any]) -> tuple[str, str]:
    return f"You are in cell {int(obs[0])} of {LENGTH}.", GOAL


def describe_only(obs: np.ndarray, info: Mapping[str, Any]) -> str:
    return f"Cell {int(obs[0])}."


def moves(obs: np.ndarray, info: Mapping[str, Any]) -> dict[str, int]:
    """No way west from the first cell."""
    west = {"walk west": 0} if obs[0] > 0 else {}
    return {"walk east": 2, "wait": 1} | west


def bad_moves(obs: np.ndarray, info: Mapping[str, Any]) -> dict[str, int]:
    return {"walk east": 2, "fly": 7}


def stand_still(description: str, commands: Sequence[str], info: Mapping[str, Any]) -> str | None:
    ORACLE_CALLS.append((description, tuple(commands), str(info.get("goal"))))
    return "wait" if "wait" in commands else None


def no_hint(description: str, commands: Sequence[str], info: Mapping[str, Any]) -> None:
    return None


def look_around(description: str, commands: Sequence[str], info: Mapping[str, Any]) -> str:
    """For the domain's own text game, whose info names another command."""
    return "look"


MINIGRID_ACTIONS = ["turn left", "turn right", "go forward", "pick up", "drop", "toggle", "done"]


def describe_minigrid(obs: Mapping[str, Any], info: Mapping[str, Any]) -> tuple[str, str]:
    return f"You face direction {int(obs['direction'])}.", str(obs["mission"])
