"""An env whose observations are not text, or whose actions are not command strings, as a
text env (``wrapper``'s docstring says what one gives): a user's describer says each state
in words, and an action list names the env's own actions.

- ``--text-describer module:function``: (observation, info) → the description, or the pair
  (description, goal). Without one: the observation where it is a ``str``, else
  ``info["description"]``.
- ``--text-actions module:NAME``: the commands and the env actions they play, one of
  - a list of command strings: command ``i`` plays the env's action ``i`` (of its
    ``Discrete`` space, counted from its ``start``), every one admissible in every state;
  - a mapping ``{command: action}``, likewise;
  - a function (observation, info) → such a list or mapping: the commands admissible in
    that state.

  Without one, the env's actions are commands, and its info gives
  ``admissible_commands``.

The commands must be distinct (case and spacing aside), none empty or longer than
``MAX_COMMAND_CHARS``, at most ``MAX_COMMANDS`` of them, and each must play one of the env's
actions: a list or mapping is checked when the env is made, a function's answer in each
state (an empty one is allowed where the episode ends); a ``ValueError`` says what is wrong.

With an action list, the env's own ``info["oracle_action"]`` (one of its actions) becomes
``info["oracle_command"]``, the first command that plays it. Success, where the env does not
say it (``info["is_success"]``), is ending (terminated, not truncated) with a positive
reward, as Minigrid's envs do.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hintrl_schemas.domains.text import MAX_COMMAND_CHARS, MAX_COMMANDS
from rl_trainer.domains.text.hooks import Describer, named, named_callable


class DescribedEnv(gym.Wrapper[str, str, Any, Any]):
    """``env`` with the describer and the action list that ``describer`` and ``actions``
    name (``module:attribute``; None for the env's own, as the module docstring says)."""

    def __init__(
        self, env: gym.Env[Any, Any], *, describer: str | None = None, actions: str | None = None
    ) -> None:
        super().__init__(env)
        self._describer: Describer | None = (
            None if describer is None else named_callable(describer, "--text-describer")
        )
        self._describer_name = describer
        self._actions_name = actions
        self._static: dict[str, int] | None = None
        self._listed: Any = None
        self.playable: dict[str, int] = {}
        """The commands admissible now, and the env action each plays."""
        if actions is not None:
            space = env.action_space
            if not isinstance(space, spaces.Discrete):
                raise ValueError(
                    f"--text-actions {actions!r} names the actions of a Discrete action "
                    f"space; {type(env.unwrapped).__name__}'s is {space}"
                )
            self._space: spaces.Discrete = space
            self._listed = named(actions, "--text-actions")
            if not callable(self._listed):
                self._static = self._playable(self._listed, final=False)

    def _playable(self, listed: Any, *, final: bool) -> dict[str, int]:
        where = f"--text-actions {self._actions_name!r}"
        if isinstance(listed, Mapping):
            pairs = list(listed.items())
        elif isinstance(listed, Sequence) and not isinstance(listed, str):
            pairs = [(command, int(self._space.start) + i) for i, command in enumerate(listed)]
        else:
            raise ValueError(
                f"{where} gave a {type(listed).__name__}, not a list of commands or a "
                "mapping {command: action}"
            )
        if not pairs and not final:
            raise ValueError(f"{where} gave no commands")
        if len(pairs) > MAX_COMMANDS:
            raise ValueError(f"{where} gave {len(pairs)} commands, more than {MAX_COMMANDS}")
        playable: dict[str, int] = {}
        seen: set[str] = set()
        for command, action in pairs:
            if not isinstance(command, str) or not command.strip():
                raise ValueError(f"{where}: {command!r} is not a command (a non-empty str)")
            if len(command) > MAX_COMMAND_CHARS:
                raise ValueError(f"{where}: {command[:40]!r}... is over {MAX_COMMAND_CHARS} chars")
            key = " ".join(command.lower().split())
            if key in seen:
                raise ValueError(f"{where}: {command!r} is there twice")
            seen.add(key)
            if isinstance(action, bool) or not isinstance(action, int | np.integer):
                raise ValueError(f"{where}: {command!r} plays {action!r}, not an action index")
            if not self._space.contains(np.int64(action)):
                raise ValueError(
                    f"{where}: {command!r} plays {action}, which is not one of the env's "
                    f"actions ({self._space})"
                )
            playable[command] = int(action)
        return playable

    def _text(
        self, obs: Any, env_info: Mapping[str, Any], *, final: bool
    ) -> tuple[str, dict[str, Any]]:
        info = dict(env_info)
        if self._describer is None:
            text = obs if isinstance(obs, str) else str(info.get("description", ""))
        else:
            said = self._describer(obs, env_info)
            if isinstance(said, tuple) and len(said) == 2 and all(isinstance(s, str) for s in said):
                text, info["goal"] = said
            elif isinstance(said, str):
                text = said
            else:
                raise ValueError(
                    f"--text-describer {self._describer_name!r} gave {said!r}, not a "
                    "description (str) or (description, goal)"
                )
        if self._listed is not None:
            self.playable = (
                self._static
                if self._static is not None
                else self._playable(self._listed(obs, env_info), final=final)
            )
            info["admissible_commands"] = list(self.playable)
            expert = info.pop("oracle_action", None)
            if expert is not None and "oracle_command" not in info:
                plays = [c for c, a in self.playable.items() if a == int(expert)]
                info["oracle_command"] = plays[0] if plays else None
        info["description"] = text
        return text, info

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[str, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        return self._text(obs, info, final=False)

    def step(self, action: str) -> tuple[str, float, bool, bool, dict[str, Any]]:
        played: Any = action
        if self._listed is not None:
            if action not in self.playable:
                raise ValueError(f"{action!r} is not admissible here")
            played = self.playable[action]
        obs, reward, terminated, truncated, env_info = self.env.step(played)
        text, info = self._text(obs, env_info, final=bool(terminated or truncated))
        if (terminated or truncated) and "is_success" not in info:
            info["is_success"] = bool(terminated) and float(reward) > 0
        return text, float(reward), bool(terminated), bool(truncated), info
