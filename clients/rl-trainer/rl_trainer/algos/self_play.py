"""Self-play: a frozen copy of the agent becomes every env's opponent, refreshed every N games.

The copy is a plain picklable callable ``(observation, mask) → action`` (the observation
without hint keys: the copy sees neutral hints), pushed with
``VecEnv.env_method("set_opponent_policy", copy)``, so it reaches SubprocVecEnv workers
too. An env that plays against such a copy defines ``set_opponent_policy``.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv

FrozenPolicy = Callable[[dict[str, np.ndarray], np.ndarray], int]


def neutral_observation(space: spaces.Dict) -> dict[str, np.ndarray]:
    """Zeros for Box keys, the last value for Discrete ones: the hint wrapper's "none"."""
    out: dict[str, np.ndarray] = {}
    for key, sub in space.spaces.items():
        if isinstance(sub, spaces.Discrete):
            out[key] = np.array(int(sub.n) - 1, dtype=np.int64)
        else:
            assert sub.shape is not None
            out[key] = np.zeros(sub.shape, dtype=np.float32)
    return out


class FrozenSB3Policy:
    """A CPU copy of an SB3 (or sb3-contrib MaskablePPO) policy playing deterministically."""

    def __init__(self, model: Any) -> None:
        from sb3_contrib.common.maskable.policies import MaskableActorCriticPolicy

        self.policy = copy.deepcopy(model.policy).to("cpu").eval()
        self.neutral = neutral_observation(model.observation_space)
        self.masked = isinstance(self.policy, MaskableActorCriticPolicy)

    def __call__(self, obs: Mapping[str, np.ndarray], mask: np.ndarray) -> int:
        batch = {k: np.asarray(v)[None] for k, v in (self.neutral | dict(obs)).items()}
        if self.masked:
            action, _ = self.policy.predict(
                batch, deterministic=True, action_masks=np.asarray(mask, dtype=bool)[None]
            )
        else:
            action, _ = self.policy.predict(batch, deterministic=True)
        return int(np.asarray(action).reshape(-1)[0])


class FrozenReinforce:
    """A copy of our REINFORCE policy playing its most probable legal action."""

    def __init__(self, model: Any) -> None:
        self.net = copy.deepcopy(model.model).eval()
        self.space = model.observation_space
        self.neutral = neutral_observation(model.observation_space)

    def __call__(self, obs: Mapping[str, np.ndarray], mask: np.ndarray) -> int:
        import torch
        from stable_baselines3.common.preprocessing import preprocess_obs

        batch = {
            k: torch.as_tensor(np.asarray(v)[None]) for k, v in (self.neutral | dict(obs)).items()
        }
        with torch.no_grad():
            tensors = preprocess_obs(batch, self.space, normalize_images=False)
            dist, _ = self.net(tensors, torch.as_tensor(np.asarray(mask, dtype=bool)[None]))
        return int(dist.probs.argmax(-1).item())


def frozen_copy(model: Any) -> FrozenPolicy:
    """The agent's frozen copy: our masked DQN's greedy policy, our REINFORCE policy, or an
    SB3 model's."""
    from rl_trainer.algos.masked_dqn import MaskedDQN
    from rl_trainer.algos.reinforce import Reinforce

    if isinstance(model, MaskedDQN):
        return model.frozen_policy().act
    if isinstance(model, Reinforce):
        return FrozenReinforce(model)
    return FrozenSB3Policy(model)


class SelfPlayRefresh:
    """Pushes a fresh copy of the agent into every env at the start and every ``every`` games."""

    def __init__(self, venv: VecEnv, model: Any, every: int) -> None:
        if every < 1:
            raise ValueError(f"the self-play refresh needs every >= 1 game, got {every}")
        self.venv = venv
        self.model = model
        self.every = every
        self.games = 0
        self.pushes = 0
        self._next = 0

    def on_step(self, infos: list[dict[str, Any]]) -> None:
        self.games += sum("episode" in info for info in infos)
        if self.games >= self._next:
            self.venv.env_method("set_opponent_policy", frozen_copy(self.model))
            self.pushes += 1
            self._next = self.games + self.every


class SelfPlayCallback(BaseCallback):
    """``SelfPlayRefresh`` for SB3's ``learn``."""

    def __init__(self, every: int) -> None:
        super().__init__()
        self.every = every
        self.refresh: SelfPlayRefresh | None = None

    def _on_training_start(self) -> None:
        self.refresh = SelfPlayRefresh(self.training_env, self.model, self.every)
        self.refresh.on_step([])

    def _on_step(self) -> bool:
        assert self.refresh is not None
        self.refresh.on_step(self.locals["infos"])
        return True
