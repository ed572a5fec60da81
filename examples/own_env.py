"""Your own environment, trained with hints: a text description and named commands are all
the text domain needs (README, "Your own environment").

    python examples/own_env.py --frames 20000          # mock-LLM hints from a local server
    python examples/own_env.py --hints oracle          # or the env's own expert

Any ``rl-trainer train`` flag may follow; ``--env own_env:make_env`` is what names the env.
"""

from __future__ import annotations

import sys
from typing import Any

import gymnasium as gym

GOAL = "Fill the can at the well, then water the plant in the garden."


class Garden(gym.Env[str, str]):
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):  # type: ignore[no-untyped-def]
        super().reset(seed=seed)
        self.place, self.full = str(self.np_random.choice(["garden", "well"])), False
        return self.describe(), self.info()

    def commands(self) -> list[str]:
        other = "well" if self.place == "garden" else "garden"
        here = {"well": ["fill the can"], "garden": ["water the plant"] if self.full else []}
        return ["wait", f"walk to the {other}", *here[self.place]]

    def expert(self) -> str:
        want = "garden" if self.full else "well"
        todo = "water the plant" if self.full else "fill the can"
        return todo if self.place == want else f"walk to the {want}"

    def describe(self) -> str:
        can = "full" if self.full else "empty"
        return f"You stand by the {self.place}, holding an {can} watering can."

    def info(self) -> dict[str, Any]:
        # The text domain reads these keys; oracle_command is optional (for --hints oracle).
        return {
            "admissible_commands": self.commands(),
            "goal": GOAL,
            "oracle_command": self.expert(),
        }

    def step(self, command: str):  # type: ignore[no-untyped-def]
        if command.startswith("walk to the "):
            self.place = command.removeprefix("walk to the ")
        self.full = self.full or command == "fill the can"
        won = command == "water the plant"
        return self.describe(), float(won), won, False, self.info() | {"is_success": won}


def make_env() -> Garden:
    return Garden()


if __name__ == "__main__":
    from rl_trainer.cli import main

    flags = sys.argv[1:]
    sys.argv = ["rl-trainer", "train", "--domain", "text", "--env", "own_env:make_env"]
    sys.argv += [] if "--hints" in flags else ["--hints", "llm", "--backend", "mock"]
    main_flags = ["--text-step-limit", "20", "--algo", "ppo", *flags]
    sys.argv += main_flags
    main()
