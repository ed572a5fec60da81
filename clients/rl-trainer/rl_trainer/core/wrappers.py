"""The hint wrapper for SB3: o'_t = {o_t, h_t, h_avail} for every env of a VecEnv (thesis 4.4).

``HintObservation`` adapts ``HintCore`` (``rl_trainer.core.hint_core``, whose docstring says
what a hinted observation shows and when a hint is asked) to SB3's ``VecEnv``: the terminal
observation in ``infos`` gets the hint keys too, each step's info says whether the action
was taken under a hint and whether it followed it (``info["hint"]``), and the info of an
episode's last step carries the episode's shares (``info["hint_episode"]``). Gymnasium's own
vector envs have ``HintVectorObservation`` (``rl_trainer.core.gym_vector``), over the same
core.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Unpack

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

from rl_trainer.core.hint_core import (
    HintCore,
    HintedVectors,
    HintMode,
    HintOptions,
    hinted_space,
    with_neutral_hints,
)
from rl_trainer.core.hint_sources import HintProvider


class HintObservation(HintedVectors, VecEnvWrapper):
    """Adds ``hint`` and ``hint_available`` to a Dict-observation VecEnv (``options``:
    ``HintOptions``, such as ``hint_every``, ``mode`` and the envs' ``domain``).

    ``hint`` is the domain's hint encoder's: by default one-hot over the actions (all zeros
    when none), or with ``encoding="index"`` the action's index, ``len(actions)`` meaning
    none (thesis Figure 5.7). Wrap the DummyVecEnv/SubprocVecEnv itself: the reset infos
    are read from it.
    """

    def __init__(
        self, venv: VecEnv, provider: HintProvider, **options: Unpack[HintOptions]
    ) -> None:
        self.core = HintCore(venv.num_envs, provider, **options)
        super().__init__(venv, observation_space=self.core.space(venv.observation_space))
        self._actions: np.ndarray | None = None

    # VecEnv ----------------------------------------------------------------------------------

    def reset(self) -> VecEnvObs:
        obs = self.venv.reset()
        assert isinstance(obs, dict)
        self.core.restart()
        return self.core.observe(obs, step_contexts(self.venv, [False] * self.num_envs, []))

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)
        self.venv.step_async(actions)

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        assert self._actions is not None
        assert isinstance(obs, dict)
        for i, info in enumerate(infos):
            info.update(self.core.record(i, int(self._actions[i]), info, bool(dones[i])))
            if dones[i] and "terminal_observation" in info:
                info["terminal_observation"] = self.core.terminal(info["terminal_observation"], i)
        contexts = step_contexts(self.venv, list(dones), infos)
        return self.core.observe(obs, contexts), rewards, dones, infos


def step_contexts(
    venv: VecEnv, dones: Sequence[bool], infos: Sequence[dict[str, Any]]
) -> list[dict[str, Any]]:
    """Each env's info for the observation a step returned (``infos`` empty: at reset)."""
    # After an auto-reset the observation is the new episode's first: its info is the reset
    # info, which SB3 keeps on the base VecEnv.
    reset_infos = venv.unwrapped.reset_infos
    return [reset_infos[i] if not infos or dones[i] else infos[i] for i in range(venv.num_envs)]


__all__ = [
    "HintMode",
    "HintObservation",
    "HintOptions",
    "hinted_space",
    "step_contexts",
    "with_neutral_hints",
]
