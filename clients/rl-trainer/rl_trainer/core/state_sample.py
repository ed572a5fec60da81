"""The VecEnv wrapper that offers a run's visited states to its sample
(``rl-trainer train --save-states N``; the sample itself: ``rl_trainer.core.saved_states``).

It sees every state a run's envs return, under the hint wrapper, and offers those whose info
carries the oracle's action, as the wire request a hint would be asked with; the
observations and the infos pass through untouched.
"""

from __future__ import annotations

import functools
from collections import deque
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

from rl_trainer.core.saved_states import SavedState, StateReservoirs
from rl_trainer.core.wrappers import step_contexts
from rl_trainer.domains.base import TrainerDomain, wire_request


class StateSample(VecEnvWrapper):
    """Offers every state of a VecEnv whose info carries the oracle's action to
    ``reservoirs``, as the wire request a hint would be asked with (``history`` actions,
    ``options``); the observations and the infos pass through untouched.

    Wrap the DummyVecEnv/SubprocVecEnv itself (the reset infos are read from it), under the
    hint wrapper, so that the states are the envs' own.
    """

    def __init__(
        self,
        venv: VecEnv,
        reservoirs: StateReservoirs,
        *,
        domain: TrainerDomain,
        env_id: str,
        seed: int,
        history: int,
        options: Mapping[str, str] | None = None,
    ) -> None:
        super().__init__(venv)
        self.reservoirs = reservoirs
        self.domain = domain
        self.env_id = env_id
        self.run_seed = seed
        self.options = dict(options or {})
        self.frame = 0
        """The frames (all envs) of the observation the agent acts on next."""
        self._history: list[deque[str]] = [deque(maxlen=history) for _ in range(self.num_envs)]
        self._actions: np.ndarray | None = None

    def start_at(self, frames: int) -> None:
        """A run resumed at ``frames`` counts on from there."""
        self.frame = frames

    def state_dict(self) -> dict[str, Any]:
        return self.reservoirs.state_dict()

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.reservoirs.load_state_dict(state)

    def states(self) -> list[SavedState]:
        return self.reservoirs.states()

    # VecEnv ----------------------------------------------------------------------------------

    def reset(self) -> VecEnvObs:
        obs = self.venv.reset()
        for h in self._history:
            h.clear()
        self._offer(obs, self.venv.unwrapped.reset_infos)
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)
        self.venv.step_async(actions)

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        assert self._actions is not None
        for i, info in enumerate(infos):
            if dones[i]:  # the observation is the next episode's first
                self._history[i].clear()
            else:
                action = int(self._actions[i])
                self._history[i].append(str(info.get("action_text") or self.domain.actions[action]))
        self.frame += self.num_envs
        self._offer(obs, step_contexts(self.venv, list(dones), infos))
        return obs, rewards, dones, infos

    def _offer(self, obs: VecEnvObs, contexts: Sequence[Mapping[str, Any]]) -> None:
        assert isinstance(obs, dict)
        for i, context in enumerate(contexts):
            if "oracle_action" not in context:  # an episode without the oracle
                continue
            self.reservoirs.offer(self.frame, functools.partial(self._saved, obs, i, context))

    def _saved(
        self, obs: Mapping[str, np.ndarray], i: int, context: Mapping[str, Any]
    ) -> SavedState:
        oracle = context["oracle_action"]
        request = wire_request(
            self.domain.name,
            self.domain.state_of(obs, i),
            self.domain.goal_of(context),
            history=tuple(self._history[i]),
            options=self.options,
        )
        return SavedState(
            env=self.env_id,
            seed=self.run_seed,
            frame=self.frame,
            frames=self.reservoirs.frames,
            oracle=None if oracle is None else self.domain.actions[int(oracle)],
            request=request,
        )
