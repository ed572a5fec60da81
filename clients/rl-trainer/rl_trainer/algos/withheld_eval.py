"""The greedy policy with the hints withheld: what the agent learnt of the task itself.

A hinted run's training success says how well the agent does with its teacher beside it; an
agent that only copies the hint scores as well as the hint. Here the same policy plays
``episodes`` episodes greedily with the neutral hint at every step (``hint_available = 0``),
on fresh envs seeded alike at every evaluation, so that successive figures differ by the
policy only. Kickstarting exists to make this number grow.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

from rl_trainer.core.wrappers import hinted_space, with_neutral_hints
from rl_trainer.domains.base import HintEncoder, is_success


class WithheldHints(VecEnvWrapper):
    """Adds the neutral ``hint`` and ``hint_available = 0`` to every observation, so that a
    hinted policy can play without a hint source."""

    def __init__(self, venv: VecEnv, encoder: HintEncoder) -> None:
        inner = venv.observation_space
        assert isinstance(inner, spaces.Dict)
        super().__init__(venv, observation_space=hinted_space(inner, encoder))
        self.encoder = encoder

    def _neutral(self, obs: VecEnvObs) -> dict[str, np.ndarray]:
        assert isinstance(obs, dict)
        return with_neutral_hints(obs, self.encoder, self.num_envs)

    def reset(self) -> VecEnvObs:
        return self._neutral(self.venv.reset())

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        return self._neutral(obs), rewards, dones, infos


def greedy_success(model: Any, venv: VecEnv, episodes: int, *, masked: bool) -> float:
    """The share of ``episodes`` that ``model``'s greedy policy wins on ``venv``; each env
    plays its share of the episodes (SB3's ``evaluate_policy`` split, which does not favour
    short episodes)."""
    n = venv.num_envs
    targets = np.array([(episodes + i) // n for i in range(n)])
    counts = np.zeros(n, dtype=np.int64)
    wins = 0
    obs = venv.reset()
    while (counts < targets).any():
        if masked:
            masks = np.stack(venv.env_method("action_masks"))
            actions, _ = model.predict(obs, deterministic=True, action_masks=masks)
        else:
            actions, _ = model.predict(obs, deterministic=True)
        obs, _, dones, infos = venv.step(actions)
        for i in np.flatnonzero(dones):
            if counts[i] < targets[i]:
                counts[i] += 1
                wins += is_success(infos[i])
    return wins / int(targets.sum())


class WithheldHintEval(BaseCallback):
    """Every ``every`` frames and at the end of training, the greedy success with the hints
    withheld, into TensorBoard (``eval/withheld_success``) and ``results``."""

    def __init__(
        self,
        make_venv: Callable[[], VecEnv],
        every: int,
        episodes: int = 100,
        *,
        masked: bool = False,
    ) -> None:
        super().__init__()
        self.make_venv = make_venv
        self.every = every
        self.episodes = episodes
        self.masked = masked
        self.results: list[tuple[int, float]] = []
        """(frames, success) per evaluation."""
        self._next = every

    def evaluate(self) -> float:
        venv = self.make_venv()
        try:
            success = greedy_success(self.model, venv, self.episodes, masked=self.masked)
        finally:
            venv.close()
        self.results.append((self.num_timesteps, success))
        self.logger.record("eval/withheld_success", success)
        return success

    def _on_step(self) -> bool:
        if self.every > 0 and self.num_timesteps >= self._next:
            self._next += self.every
            self.evaluate()
        return True

    def _on_training_end(self) -> None:
        if not self.results or self.results[-1][0] != self.num_timesteps:
            self.evaluate()

    def state_dict(self) -> dict[str, Any]:
        """The curve so far and the next evaluation's frames, for a checkpoint."""
        return {"results": list(self.results), "next": self._next}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.results = [(int(f), float(s)) for f, s in state["results"]]
        self._next = int(state["next"])

    def summary(self) -> dict[str, Any]:
        return {
            "episodes": self.episodes,
            "final_success": self.results[-1][1] if self.results else None,
            "curve": [[frames, round(success, 4)] for frames, success in self.results],
        }
