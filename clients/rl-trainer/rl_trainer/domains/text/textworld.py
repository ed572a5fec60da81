"""TextWorld games as text envs (``--env textworld:PATH``, PATH a game file or a folder of
them): the room's description, its admissible commands, the objective as the goal, the
walkthrough's next command (``policy_commands[0]``) as the oracle, and success from winning.

Needs the ``textworld`` extra (``pip install -e '.[textworld]'``); imported only when such an
env is made.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym

PREFIX = "textworld:"
GAME_SUFFIXES = (".z8", ".ulx")


def game_files(path: str | Path) -> list[Path]:
    """The games ``path`` names: itself, or the game files in that folder, sorted."""
    path = Path(path)
    games = (
        sorted(p for p in path.iterdir() if p.suffix in GAME_SUFFIXES) if path.is_dir() else [path]
    )
    if not games or not all(g.is_file() for g in games):
        raise FileNotFoundError(f"no TextWorld games at {path} (make some with text-games)")
    return games


class TextWorldEnv(gym.Env[str, str]):
    """Several TextWorld games as one text env. A reset with a seed plays game ``seed mod
    len(games)`` (so seeds 0 to n-1 play each game once: ``hint-eval``'s held-out games); one
    without plays one drawn by the env's seeded generator (a seeded run sees the same
    sequence of games)."""

    def __init__(self, games: list[Path], max_steps: int = 100) -> None:
        import textworld
        import textworld.gym

        infos = textworld.EnvInfos(
            admissible_commands=True,
            policy_commands=True,
            won=True,
            lost=True,
            objective=True,
            inventory=True,
            description=True,
        )
        # One registered env per game, each started on first use (a game is a process of
        # its own in the Glulx/Z-machine interpreter).
        self._ids = [
            textworld.gym.register_game(str(g), request_infos=infos, max_episode_steps=max_steps)
            for g in games
        ]
        self._make = textworld.gym.make
        self._envs: dict[str, Any] = {}
        self._env: Any = None
        self.game: Path = games[0]
        self._games = games

    def _info(self, infos: dict[str, Any]) -> dict[str, Any]:
        policy = infos.get("policy_commands") or []
        return {
            "description": infos.get("description") or "",
            "admissible_commands": list(infos.get("admissible_commands") or []),
            "goal": infos.get("objective") or "",
            "inventory": infos.get("inventory") or "",
            "oracle_command": policy[0] if policy else None,
            "won": bool(infos.get("won")),
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[str, dict[str, Any]]:
        super().reset(seed=seed)
        k = (
            seed % len(self._ids)
            if seed is not None
            else int(self.np_random.integers(len(self._ids)))
        )
        self.game = self._games[k]
        with warnings.catch_warnings():
            # jericho warns (when it loads a game, at its first reset) that a generated game
            # is not one of the classic games it scores; TextWorld's infos say who won.
            warnings.filterwarnings("ignore", message=".*is not fully supported")
            if self._ids[k] not in self._envs:
                self._envs[self._ids[k]] = self._make(self._ids[k])
            self._env = self._envs[self._ids[k]]
            _, infos = self._env.reset()
        info = self._info(infos)
        return info["description"], info

    def step(self, action: str) -> tuple[str, float, bool, bool, dict[str, Any]]:
        _, _score, done, infos = self._env.step(action)
        info = self._info(infos)
        info["is_success"] = info["won"]
        # TextWorld's score is cumulative; the reward is winning (1) or not (0).
        return info["description"], float(info["won"]), bool(done), False, info

    def close(self) -> None:
        for env in self._envs.values():
            env.close()
        self._envs.clear()
