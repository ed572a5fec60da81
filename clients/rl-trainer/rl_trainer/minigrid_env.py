"""Minigrid/BabyAI on the trainer's side: the env factory, the hint request of an observation,
and the BabyAI bot as an oracle.

>>> env = make_env("BabyAI-GoToObj-v0", oracle=True)
>>> obs, info = env.reset(seed=0)
>>> sorted(obs), info["mission"], info["oracle_action"]
(['direction', 'image'], 'go to the green key', 2)
>>> hint_request(obs, info["mission"], history=["left"])["state"]["direction"]
2
"""

from __future__ import annotations

import contextlib
import io
import zlib
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hintrl_schemas.domains.minigrid import ACTIONS

MISSION_TOKENS = 32
"""Mission length in words for the "+Text" observation; longer missions are cut."""

# BabyAI's mission grammar (minigrid.envs.babyai.core.verifier), colours and object types.
_BABYAI_WORDS = (  # noqa: SIM905 - a sentence of words reads better than 33 list items
    "go to the a pick up open put next and then after you your on left right in front of "
    "behind door key ball box goal object red green blue purple yellow grey"
).split()
_WORD_IDS = {word: i + 1 for i, word in enumerate(_BABYAI_WORDS)}


def word_id(word: str) -> int:
    """A word's id in 1..255: fixed for BabyAI's words, a stable hash for any other.

    >>> word_id("go"), word_id("key") == word_id("key")
    (1, True)
    """
    known = _WORD_IDS.get(word)
    if known is not None:
        return known
    free = 255 - len(_WORD_IDS)
    return len(_WORD_IDS) + 1 + zlib.crc32(word.encode()) % free


class QuietReset(gym.Wrapper[Any, Any, Any, Any]):
    """Keeps BabyAI's level generator quiet: it prints "Sampling rejected…" on reset."""

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        with contextlib.redirect_stdout(io.StringIO()):
            return self.env.reset(**kwargs)


class MissionObservation(gym.ObservationWrapper[Any, Any, Any]):
    """Image and direction, plus the mission as word ids when asked (the thesis's "+Text").

    The ids are the same in every env and process: BabyAI's words (a small grammar) have
    fixed ids, any other word a stable hash into the ids left.
    """

    def __init__(self, env: gym.Env[Any, Any], *, mission: bool) -> None:
        super().__init__(env)
        inner = env.observation_space
        assert isinstance(inner, spaces.Dict)
        fields: dict[str, spaces.Space[Any]] = {
            "image": inner["image"],
            "direction": spaces.Discrete(4),
        }
        if mission:
            fields["mission"] = spaces.Box(0, 255, (MISSION_TOKENS,), dtype=np.int64)
        self.observation_space = spaces.Dict(fields)
        self._mission = mission

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        out = {"image": observation["image"], "direction": observation["direction"]}
        if self._mission:
            ids = np.zeros(MISSION_TOKENS, dtype=np.int64)
            words = str(observation["mission"]).lower().replace(",", "").split()
            for i, word in enumerate(words[:MISSION_TOKENS]):
                ids[i] = word_id(word)
            out["mission"] = ids
        return out


def make_env(
    env_id: str, *, mission_tokens: bool = False, oracle: bool = False
) -> gym.Env[Any, Any]:
    """The env as the trainer sees it; ``oracle`` adds the bot's action to every info."""
    import minigrid  # noqa: F401 - registers the Minigrid and BabyAI ids

    env = gym.make(env_id)
    return MissionObservation(HintInfo(QuietReset(env), oracle=oracle), mission=mission_tokens)


def mission_of(env: gym.Env[Any, Any]) -> str:
    return str(env.unwrapped.mission)  # type: ignore[attr-defined]


def hint_request(
    obs: dict[str, Any],
    mission: str,
    *,
    history: Sequence[str] = (),
    options: dict[str, str] | None = None,
    deadline_ms: int | None = None,
) -> dict[str, Any]:
    """The wire request for this observation (``hintrl_schemas`` validates it server-side)."""
    request: dict[str, Any] = {
        "domain": "minigrid",
        "state": {"image": obs["image"].tolist(), "direction": int(obs["direction"])},
        "history": list(history),
        "goal": mission,
    }
    if options:
        request["options"] = options
    if deadline_ms is not None:
        request["deadline_ms"] = deadline_ms
    return request


class BotOracle:
    """The BabyAI bot for one env: recreated at every reset, replanned every step.

    It is told the action the agent really took, so it replans from where the agent is
    when the agent did not follow it.
    """

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        self.env = env
        self._bot: Any = None

    def reset(self) -> int:
        from minigrid.utils.baby_ai_bot import BabyAIBot

        self._bot = BabyAIBot(self.env.unwrapped)  # type: ignore[no-untyped-call]
        return self._suggest(None)

    def step(self, action_taken: int) -> int:
        return self._suggest(action_taken)

    def _suggest(self, action_taken: int | None) -> int:
        if self._bot is None:
            return self.reset()
        try:
            return int(self._bot.replan(action_taken))
        except Exception:
            from minigrid.utils.baby_ai_bot import BabyAIBot

            self._bot = BabyAIBot(self.env.unwrapped)  # type: ignore[no-untyped-call]
            try:
                return int(self._bot.replan())
            except Exception:
                return ACTIONS.index("done")


class HintInfo(gym.Wrapper[Any, Any, Any, Any]):
    """Puts what a hint source needs into ``info``: the mission, and the bot's next action.

    It runs inside each env (also in a SubprocVecEnv's workers), where the bot can see the
    full grid.
    """

    def __init__(self, env: gym.Env[Any, Any], *, oracle: bool) -> None:
        super().__init__(env)
        self._oracle = BotOracle(env) if oracle else None

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        info["mission"] = mission_of(self.env)
        if self._oracle is not None:
            info["oracle_action"] = self._oracle.reset()
        return obs, info

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        info["mission"] = mission_of(self.env)
        if self._oracle is not None and not (terminated or truncated):
            info["oracle_action"] = self._oracle.step(int(action))
        return obs, reward, terminated, truncated, info
