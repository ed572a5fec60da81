"""``TextKeyDoor-v0``: the text domain's own small game, its default env (what the
conformance suites and the short tests play; no download, no game files).

Two rooms, a key in one of them, a locked door in the hall: take the key, unlock the door,
open it and leave. Its admissible commands change with the state, and its oracle (the
shortest plan's next command) is exact.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

ENV_ID = "TextKeyDoor-v0"
GOAL = "Take the key, unlock the door with it, open the door and go through it."


class KeyDoorEnv(gym.Env[str, str]):
    """A text env in the sense of ``rl_trainer.domains.text.wrapper``."""

    def __init__(self) -> None:
        self.room = "hall"
        self.key_at = "study"
        self.has_key = self.unlocked = self.opened = False

    def _commands(self) -> list[str]:
        other = "study" if self.room == "hall" else "hall"
        commands = ["look", "inventory", f"go to the {other}"]
        if self.key_at == self.room:
            commands.append("take the key")
        if self.room == "hall":
            if self.has_key and not self.unlocked:
                commands.append("unlock the door with the key")
            if self.unlocked and not self.opened:
                commands.append("open the door")
            if self.opened:
                commands.append("go through the door")
        return sorted(commands)

    def expert(self) -> str:
        """The shortest plan's next command."""
        if not self.has_key:
            return "take the key" if self.key_at == self.room else f"go to the {self.key_at}"
        if self.room != "hall":
            return "go to the hall"
        if not self.unlocked:
            return "unlock the door with the key"
        return "go through the door" if self.opened else "open the door"

    def _describe(self) -> str:
        parts = [f"You are in the {self.room}."]
        if self.key_at == self.room:
            parts.append("A small key lies on the floor.")
        if self.room == "hall":
            state = "open" if self.opened else "unlocked" if self.unlocked else "locked"
            parts.append(f"A {state} door leads outside.")
        return " ".join(parts)

    def _info(self) -> dict[str, Any]:
        return {
            "admissible_commands": self._commands(),
            "goal": GOAL,
            "inventory": "You carry a key." if self.has_key else "You carry nothing.",
            "oracle_command": self.expert(),
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[str, dict[str, Any]]:
        super().reset(seed=seed)
        self.room = "hall"
        self.key_at = "hall" if self.np_random.random() < 0.5 else "study"
        self.has_key = self.unlocked = self.opened = False
        return self._describe(), self._info()

    def step(self, action: str) -> tuple[str, float, bool, bool, dict[str, Any]]:
        if action not in self._commands():
            raise ValueError(f"{action!r} is not admissible here")
        if action.startswith("go to the "):
            self.room = action.removeprefix("go to the ")
        elif action == "take the key":
            self.has_key, self.key_at = True, "inventory"
        elif action.startswith("unlock"):
            self.unlocked = True
        elif action == "open the door":
            self.opened = True
        won = action == "go through the door"
        info = self._info() | {"is_success": won}
        return ("You step outside." if won else self._describe()), float(won), won, False, info
