"""A text env as the trainer's core needs it: a fixed ``Discrete(MAX_COMMANDS)`` over the
current admissible commands, an action mask, hashed n-gram features, the wire state as bytes,
and the oracle's next command as an index.

A *text env* is any Gymnasium env whose actions are command strings and that says, at every
reset and step:

- what the agent sees: the observation itself when it is a ``str``, else
  ``info["description"]``;
- ``info["admissible_commands"]``: the commands it accepts now (a list of ``str``);
- optionally ``info["goal"]`` (or TextWorld's ``info["objective"]``), ``info["inventory"]``,
  ``info["oracle_command"]`` (an expert's next command, for oracle hints) and
  ``info["is_success"]`` (or ``info["won"]``) when an episode ends.

Slot ``i`` is the ``i``-th admissible command; slots past the list are masked. Commands past
``MAX_COMMANDS`` are never offered (their states are rare in the games we ship; a larger
``MAX_COMMANDS`` is a schema change). The featurizer hashes word unigrams and bigrams
(CRC32, so the same in every process; no vocabulary to fit, no model to download): a bag of
the observation, inventory and goal, and one bag per command slot, so that the policy can
tell the commands apart wherever they sit in the list.
"""

from __future__ import annotations

import copy
import itertools
import json
import re
import zlib
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hintrl_schemas.domains.text import (
    MAX_COMMAND_CHARS,
    MAX_COMMANDS,
    MAX_INVENTORY_CHARS,
    MAX_OBSERVATION_CHARS,
)
from rl_trainer.domains.text.hooks import TextOracle

TEXT_FEATURES = 256
COMMAND_FEATURES = 64
WIRE_BYTES = MAX_OBSERVATION_CHARS * 2 + MAX_COMMANDS * (MAX_COMMAND_CHARS + 4) + 2 * 1024
"""Room for the JSON of the largest state (UTF-8 may take more than a byte a character; the
text is cut to fit, never the JSON)."""
_WORD = re.compile(r"[a-z0-9]+")
WASTED_TURN = "(no command: an empty slot)"
"""What a request's history says for a masked slot played anyway."""


def hashed_ngrams(text: str, size: int) -> np.ndarray:
    """Which of ``size`` buckets the words and word pairs of ``text`` fall into (0 or 1)."""
    tokens = _WORD.findall(text.lower())
    grams = tokens + [f"{a} {b}" for a, b in itertools.pairwise(tokens)]
    out = np.zeros(size, dtype=np.float32)
    for gram in grams:
        out[zlib.crc32(gram.encode()) % size] = 1.0
    return out


def encode_wire(state: Mapping[str, Any]) -> np.ndarray:
    """The wire state as zero-padded UTF-8 JSON bytes (an observation key a VecEnv keeps)."""
    raw = json.dumps(state, ensure_ascii=False, separators=(",", ":")).encode()
    if len(raw) > WIRE_BYTES:
        raise ValueError(f"a text state of {len(raw)} bytes does not fit {WIRE_BYTES}")
    out = np.zeros(WIRE_BYTES, dtype=np.uint8)
    out[: len(raw)] = np.frombuffer(raw, dtype=np.uint8)
    return out


def decode_wire(row: np.ndarray) -> dict[str, Any]:
    raw = np.asarray(row, dtype=np.uint8).tobytes().rstrip(b"\0")
    state: dict[str, Any] = json.loads(raw.decode())
    return state


def _text_of(obs: Any, info: Mapping[str, Any]) -> str:
    text = obs if isinstance(obs, str) else info.get("description", "")
    return str(text)[:MAX_OBSERVATION_CHARS]


def goal_of(info: Mapping[str, Any]) -> str:
    return str(info.get("goal") or info.get("objective") or "")


def _commands_of(info: Mapping[str, Any]) -> list[str]:
    """The admissible commands that fit the wire, first occurrence of each kept."""
    if "admissible_commands" not in info:
        raise ValueError(
            "a text env's info must carry 'admissible_commands' at every reset and step "
            "(or name its actions with --text-actions)"
        )
    kept: list[str] = []
    seen: set[str] = set()
    for command in info["admissible_commands"]:
        key = " ".join(str(command).lower().split())
        if key and key not in seen and len(command) <= MAX_COMMAND_CHARS:
            kept.append(str(command))
            seen.add(key)
    return kept[:MAX_COMMANDS]


class TextCommands(gym.Wrapper[Any, Any, Any, Any]):
    """A text env with slot actions, a mask, features and the wire state (module docstring).

    ``oracle`` puts ``info["oracle_action"]`` (the slot of ``info["oracle_command"]``, or of
    what ``oracle_hook`` answers where one is given; None when there is no answer or it is
    not admissible) into every reset and non-final step, in a share ``oracle_sample`` of the
    episodes. ``limit`` truncates an episode after that many
    steps. A masked slot is a wasted turn: the state stays, the step counts, no reward.
    """

    def __init__(
        self,
        env: gym.Env[Any, str],
        *,
        limit: int = 50,
        oracle: bool = False,
        oracle_sample: float = 1.0,
        oracle_hook: TextOracle | None = None,
    ) -> None:
        super().__init__(env)
        self.limit = limit
        self.oracle = oracle
        self.oracle_hook = oracle_hook
        self.oracle_sample = oracle_sample
        self.observation_space = spaces.Dict(
            {
                "text": spaces.Box(0.0, 1.0, (TEXT_FEATURES,), dtype=np.float32),
                "commands": spaces.Box(
                    0.0, 1.0, (MAX_COMMANDS, COMMAND_FEATURES), dtype=np.float32
                ),
                "wire": spaces.Box(0, 255, (WIRE_BYTES,), dtype=np.uint8),
            }
        )
        self.action_space = spaces.Discrete(MAX_COMMANDS)
        self.commands: list[str] = []
        self.steps = 0
        self._last: tuple[dict[str, np.ndarray], dict[str, Any]] | None = None
        self._draws = np.random.default_rng(0)
        self._on = True

    def action_masks(self) -> np.ndarray:
        mask = np.zeros(MAX_COMMANDS, dtype=bool)
        mask[: len(self.commands)] = True
        return mask

    def _observe(
        self, obs: Any, info: dict[str, Any], *, final: bool = False
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        self.commands = _commands_of(info)
        text = _text_of(obs, info)
        inventory = info.get("inventory")
        state: dict[str, Any] = {"observation": text, "admissible": list(self.commands)}
        if inventory:
            state["inventory"] = str(inventory)[:MAX_INVENTORY_CHARS]
        goal = goal_of(info)
        commands = np.zeros((MAX_COMMANDS, COMMAND_FEATURES), dtype=np.float32)
        for i, command in enumerate(self.commands):
            commands[i] = hashed_ngrams(command, COMMAND_FEATURES)
        features = hashed_ngrams(f"{text}\n{inventory or ''}\n{goal}", TEXT_FEATURES)
        out = {"text": features, "commands": commands, "wire": encode_wire(state)}
        info = dict(info)
        info["action_mask"] = self.action_masks()
        info["goal"] = goal
        if self.oracle and self._on and not final:  # a final step carries no oracle
            expert = (
                info.get("oracle_command")
                if self.oracle_hook is None
                else self.oracle_hook(text, list(self.commands), info)
            )
            if expert is not None and not isinstance(expert, str):
                raise ValueError(f"the text oracle gave {expert!r}, not a command or None")
            wanted = " ".join(str(expert).lower().split()) if expert else None
            slots = [" ".join(c.lower().split()) for c in self.commands]
            info["oracle_action"] = slots.index(wanted) if wanted in slots else None
        return out, info

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        if seed is not None:
            self._draws = np.random.default_rng([seed, 0x7E47])
        self._on = self.oracle_sample >= 1 or bool(self._draws.random() < self.oracle_sample)
        self.steps = 0
        self._last = self._observe(obs, dict(info))
        return self._last

    def step(
        self, action: np.int64 | int
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        assert self._last is not None, "reset before step"
        self.steps += 1
        index = int(action)
        if 0 <= index < len(self.commands):
            command = self.commands[index]
            obs, reward, terminated, truncated, info = self.env.step(command)
            out, info = self._observe(obs, dict(info), final=bool(terminated or truncated))
            info["action_text"] = command
        else:
            (out, info), reward, terminated, truncated = self._last, 0.0, False, False
            # New data every step: the caller may keep (and change) what it was given.
            out = {key: value.copy() for key, value in out.items()}
            info = copy.deepcopy(info) | {"action_text": WASTED_TURN}
        truncated = bool(truncated) or (not terminated and self.steps >= self.limit)
        if terminated or truncated:
            info["is_success"] = bool(info.get("is_success", info.get("won", False)))
            info.pop("oracle_action", None)
        self._last = (out, info)
        return out, float(reward), bool(terminated), truncated, info


def state_of(obs: Mapping[str, np.ndarray], i: int) -> dict[str, Any]:
    """Env ``i``'s wire ``state`` (``hintrl_schemas.domains.text.TextState``)."""
    return decode_wire(obs["wire"][i])


def admissible_of(obs: Mapping[str, np.ndarray], i: int) -> Sequence[str]:
    commands: Sequence[str] = state_of(obs, i)["admissible"]
    return commands
