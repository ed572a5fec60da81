"""Hints for any RL library: a Gymnasium vector wrapper, ``HintVectorObservation``.

Gymnasium's vector API (``gymnasium.vector.VectorEnv``) is what CleanRL, TorchRL's
``GymWrapper`` and most hand-written loops step, so this wrapper is the way to hints without
SB3. It adapts the same ``HintCore`` as the SB3 wrapper (``rl_trainer.core.hint_core``'s
docstring says what a hinted observation shows and when a hint is asked): the same hint
sources, client, schedule and counts, and, for the same states, the same observations.

>>> from rl_trainer.core.hint_sources import OracleHints
>>> from rl_trainer.domains import DEFAULT_DOMAIN, get_domain
>>> domain = get_domain(DEFAULT_DOMAIN)
>>> envs = make_vector_env(domain, domain.default_env, 2, oracle=True)
>>> envs = HintVectorObservation(envs, OracleHints(domain.actions), domain=domain)
>>> obs, infos = envs.reset(seed=0)
>>> {"hint", "hint_available"} <= set(obs), obs["hint_available"].ravel().tolist()
(True, [1.0, 1.0])
>>> shown = obs["hint"].argmax(axis=1)
>>> shown.tolist() == infos["oracle_action"].tolist()
True
>>> obs, rewards, terminations, truncations, infos = envs.step(shown)
>>> infos["hint"]["followed"].tolist()
[True, True]
>>> envs.close()

Gymnasium's autoreset modes: with ``NEXT_STEP`` (the default of ``SyncVectorEnv`` and
``AsyncVectorEnv``) a row that ends an episode shows the hint of the step that led to it, and
the next step, which resets that env and ignores its action, asks for the new episode's
first hint; with ``SAME_STEP`` the row is the new episode's first and ``infos["final_obs"]``
gets the hint keys instead. ``DISABLED`` is refused: the wrapper could not tell a reset
from a step.

The infos say, for each env that took an action, whether it was taken under a hint and
whether it followed it (``infos["hint"]["available"]``, ``["followed"]``), and for each
env whose episode ended, the episode's shares (``infos["hint_episode"]``; ``followed`` is
NaN where no step was hinted: Gymnasium's batched infos hold numbers). The masks
``infos["_hint"]`` and ``infos["_hint_episode"]`` say which envs have them.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Unpack

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, SyncVectorEnv, VectorEnv, VectorWrapper
from gymnasium.vector.utils import batch_space

from rl_trainer.core.hint_core import HintCore, HintedVectors, HintOptions
from rl_trainer.core.hint_sources import HintProvider
from rl_trainer.domains import TrainerDomain

_MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)


class HintVectorObservation(HintedVectors, VectorWrapper):
    """Adds ``hint`` and ``hint_available`` to a Dict-observation Gymnasium vector env; its
    ``options`` are SB3's ``HintObservation``'s (``HintOptions``: ``hint_every``, ``mode``,
    the envs' ``domain``, …).

    ``hint`` is the domain's hint encoder's: by default one-hot over the actions (all zeros
    when none), or with ``encoding="index"`` the action's index, ``len(actions)`` meaning
    none. The envs' infos must be batchable: ``make_vector_env`` builds such a vector env
    of a hintrl domain.
    """

    def __init__(
        self, env: VectorEnv, provider: HintProvider, **options: Unpack[HintOptions]
    ) -> None:
        super().__init__(env)
        self.autoreset_mode = env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        if self.autoreset_mode not in _MODES:
            raise ValueError(
                f"hints need a vector env that resets its envs itself (NEXT_STEP or "
                f"SAME_STEP), got {self.autoreset_mode}"
            )
        self.core = HintCore(env.num_envs, provider, **options)
        self.single_observation_space = self.core.space(env.single_observation_space)
        self.observation_space = batch_space(self.single_observation_space, env.num_envs)
        # NEXT_STEP: the envs whose episode ended at the last step, reset by the next one.
        self._resetting = np.zeros(env.num_envs, dtype=bool)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        obs, infos = self.env.reset(seed=seed, options=options)
        self._resetting[:] = False
        self.core.restart()
        return self.core.observe(obs, per_env(infos, self.num_envs)), infos

    def step(
        self, actions: Any
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        obs, rewards, terminations, truncations, infos = self.env.step(actions)
        taken = np.asarray(actions).reshape(self.num_envs)
        ended = np.logical_or(terminations, truncations)
        contexts = per_env(infos, self.num_envs)
        same_step = self.autoreset_mode == AutoresetMode.SAME_STEP
        # SAME_STEP: an ended env's step info is its final_info; its top level is the reset's.
        finals = per_env(infos.get("final_info", {}), self.num_envs) if same_step else contexts
        for i in range(self.num_envs):
            if self._resetting[i]:
                continue  # this step reset the env: its action was not taken
            done = bool(ended[i])
            added = self.core.record(i, int(taken[i]), finals[i] if done else contexts[i], done)
            if "hint_episode" in added and added["hint_episode"]["followed"] is None:
                added["hint_episode"]["followed"] = float("nan")
            infos = self._add_info(infos, added, i)
            if same_step and done:
                infos["final_obs"][i] = self.core.terminal(infos["final_obs"][i], i)
        hinted = self.core.observe(obs, contexts, ended=None if same_step else ended)
        self._resetting = np.zeros_like(ended) if same_step else ended
        return hinted, rewards, terminations, truncations, infos


def per_env(infos: Mapping[str, Any], n: int) -> list[dict[str, Any]]:
    """Gymnasium's batched infos (each key an array over the envs, ``_key`` its mask) as one
    dict per env, with plain Python numbers (as a single env gave them)."""
    out: list[dict[str, Any]] = [{} for _ in range(n)]
    for key, value in infos.items():
        if key.startswith("_"):
            continue
        mask = infos.get(f"_{key}")
        rows = per_env(value, n) if isinstance(value, Mapping) else value
        for i in range(n):
            if mask is None or mask[i]:
                row = rows[i]
                out[i][key] = row.item() if isinstance(row, np.generic) else row
    return out


class BatchableInfo(gym.Wrapper[Any, Any, Any, Any]):
    """Leaves out the info entries that are None: Gymnasium batches an info key into an
    array typed by the first env that gave it, and a None beside a number breaks it (the
    oracle's ``None``, no answer, beside another env's action). A key left out reads the
    same to the hints: ``info.get(key)`` is None either way."""

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        return obs, _without_none(info)

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, _without_none(info)


def _without_none(info: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in info.items() if v is not None}


def make_vector_env(
    domain: TrainerDomain,
    env_id: str | None,
    n_envs: int,
    *,
    oracle: bool = False,
    options: Any = None,
    autoreset_mode: AutoresetMode = AutoresetMode.NEXT_STEP,
) -> SyncVectorEnv:
    """``n_envs`` envs of ``domain`` (its ``make_env``'s, ``oracle`` putting the oracle's
    action into every info) as a Gymnasium ``SyncVectorEnv`` whose infos batch."""

    def make() -> gym.Env[Any, Any]:
        return BatchableInfo(domain.make_env(env_id, oracle=oracle, options=options))

    return SyncVectorEnv([make] * n_envs, autoreset_mode=autoreset_mode)
