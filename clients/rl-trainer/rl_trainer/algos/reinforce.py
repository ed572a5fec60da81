"""REINFORCE with a learned baseline (the thesis's supplementary evaluation), in plain torch.

Each update uses ``n_steps`` steps of every env: the return of each step is the discounted
sum of the rewards that follow it in its episode, bootstrapped from the baseline where the
rollout cuts an episode short, and where the env truncates it (a time limit,
``TimeLimit.truncated``): a truncated episode has not ended, so its tail is worth the
baseline's value of the terminal observation, as SB3 bootstraps PPO and A2C. Only a
terminated episode's tail is worth 0. The policy gradient weights each log-probability by the
return less the baseline; the baseline regresses on the return; an entropy bonus keeps the
policy exploring. It reuses SB3's VecEnv and observation preprocessing, so the hint wrapper
and the logging are the same as for PPO, A2C and DQN.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.preprocessing import preprocess_obs
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import VecEnv
from torch import nn

StepCallback = Callable[[int, list[dict[str, Any]]], None]
"""Called after every vector step with the frames so far and the step's infos."""
BoundaryCallback = Callable[[int], None]
"""Called with the frames so far after each update, where the agent's state is whole (no
rollout under way), so that the caller may take a checkpoint (``state_dict``)."""


@dataclass(frozen=True)
class ReinforceConfig:
    learning_rate: float = 7e-4
    gamma: float = 0.99
    n_steps: int = 128
    ent_coef: float = 0.01
    value_coef: float = 0.5
    max_grad_norm: float = 0.5


MASKED_LOGIT = -1e8


class PolicyWithBaseline(nn.Module):
    def __init__(
        self,
        observation_space: spaces.Dict,
        n_actions: int,
        features_extractor: type[BaseFeaturesExtractor],
    ) -> None:
        super().__init__()
        self.features = features_extractor(observation_space)
        dim = self.features.features_dim
        self.policy = nn.Sequential(nn.Linear(dim, 64), nn.Tanh(), nn.Linear(64, n_actions))
        self.baseline = nn.Sequential(nn.Linear(dim, 64), nn.Tanh(), nn.Linear(64, 1))

    def forward(
        self, obs: dict[str, torch.Tensor], masks: torch.Tensor | None = None
    ) -> tuple[torch.distributions.Categorical, torch.Tensor]:
        """``masks``: the legal actions; an illegal one gets no probability at all."""
        features = self.features(obs)
        logits = self.policy(features)
        if masks is not None:
            # Finite, unlike -inf, so that the entropy stays a number (0·logit = 0).
            logits = logits.masked_fill(~masks, MASKED_LOGIT)
        return torch.distributions.Categorical(logits=logits), self.baseline(features).squeeze(-1)


class Reinforce:
    def __init__(
        self,
        env: VecEnv,
        *,
        seed: int,
        features_extractor: type[BaseFeaturesExtractor],
        config: ReinforceConfig = ReinforceConfig(),
        masked: bool = False,
    ) -> None:
        """``features_extractor``: the domain's (``TrainerDomain.features_extractor()``);
        ``masked``: sample only legal actions, from the envs' ``action_masks()``."""
        set_random_seed(seed)
        assert isinstance(env.observation_space, spaces.Dict)
        assert isinstance(env.action_space, spaces.Discrete)
        self.env = env
        self.config = config
        self.observation_space = env.observation_space
        self.model = PolicyWithBaseline(
            env.observation_space, int(env.action_space.n), features_extractor
        )
        self.optimizer = torch.optim.Adam(self.model.parameters(), lr=config.learning_rate)
        self.num_timesteps = 0
        self.updates = 0
        self.masked = masked

    def state_dict(self) -> dict[str, Any]:
        """The policy and baseline, the optimiser and the counters, for a checkpoint taken
        between two updates (the actions are sampled from torch's global RNG)."""
        return {
            "model": self.model.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "num_timesteps": self.num_timesteps,
            "updates": self.updates,
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.model.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.num_timesteps = int(state["num_timesteps"])
        self.updates = int(state["updates"])

    def _masks(self) -> torch.Tensor | None:
        if not self.masked:
            return None
        return torch.as_tensor(np.stack(self.env.env_method("action_masks")).astype(bool))

    def _tensor(self, obs: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
        as_tensors = {k: torch.as_tensor(v) for k, v in obs.items()}
        processed = preprocess_obs(as_tensors, self.observation_space, normalize_images=False)
        assert isinstance(processed, dict)
        return processed

    def predict(self, obs: dict[str, np.ndarray], deterministic: bool = True) -> np.ndarray:
        with torch.no_grad():
            dist, _ = self.model(self._tensor(obs))
            action = dist.probs.argmax(-1) if deterministic else dist.sample()
        result: np.ndarray = action.numpy()
        return result

    def _bootstrap_truncated(
        self, reward: np.ndarray, infos: list[dict[str, Any]] | tuple[dict[str, Any], ...]
    ) -> torch.Tensor:
        """The step's rewards, plus gamma times the baseline's value of the terminal
        observation for each env whose episode was truncated, not terminated (the return
        then stops at the step as for any ended episode)."""
        out = torch.as_tensor(reward, dtype=torch.float32).clone()
        truncated = [
            i
            for i, info in enumerate(infos)
            if info.get("TimeLimit.truncated", False) and "terminal_observation" in info
        ]
        if not truncated:
            return out
        finals = [infos[i]["terminal_observation"] for i in truncated]
        batch = {k: np.stack([np.asarray(f[k]) for f in finals]) for k in finals[0]}
        with torch.no_grad():
            _, value = self.model(self._tensor(batch))
        out[truncated] += self.config.gamma * value
        return out

    def learn(
        self,
        total_timesteps: int,
        on_step: StepCallback | None = None,
        on_update: Callable[[dict[str, float]], None] | None = None,
        on_checkpoint: BoundaryCallback | None = None,
    ) -> Reinforce:
        """Trains until ``total_timesteps`` frames (counting those of an earlier call or a
        checkpoint's); ``on_checkpoint`` after each update."""
        cfg = self.config
        n_envs = self.env.num_envs
        obs = self.env.reset()
        assert isinstance(obs, dict)
        while self.num_timesteps < total_timesteps:
            log_probs, values, entropies, rewards, dones = [], [], [], [], []
            for _ in range(cfg.n_steps):
                dist, value = self.model(self._tensor(obs), self._masks())
                action = dist.sample()
                next_obs, reward, done, infos = self.env.step(action.numpy())
                assert isinstance(next_obs, dict)
                obs = next_obs
                log_probs.append(dist.log_prob(action))
                values.append(value)
                entropies.append(dist.entropy())
                rewards.append(self._bootstrap_truncated(reward, infos))
                dones.append(torch.as_tensor(done, dtype=torch.float32))
                self.num_timesteps += n_envs
                if on_step is not None:
                    on_step(self.num_timesteps, list(infos))
            with torch.no_grad():
                _, running = self.model(self._tensor(obs))
            returns = []
            for step_reward, step_done in zip(reversed(rewards), reversed(dones), strict=True):
                running = step_reward + cfg.gamma * running * (1 - step_done)
                returns.append(running)
            returns_t = torch.stack(returns[::-1])
            values_t = torch.stack(values)
            advantage = returns_t - values_t.detach()
            policy_loss = -(torch.stack(log_probs) * advantage).mean()
            value_loss = (returns_t - values_t).pow(2).mean()
            entropy = torch.stack(entropies).mean()
            loss = policy_loss + cfg.value_coef * value_loss - cfg.ent_coef * entropy
            self.optimizer.zero_grad()
            loss.backward()  # type: ignore[no-untyped-call]
            nn.utils.clip_grad_norm_(self.model.parameters(), cfg.max_grad_norm)
            self.optimizer.step()
            self.updates += 1
            if on_update is not None:
                on_update(
                    {
                        "train/policy_loss": policy_loss.item(),
                        "train/value_loss": value_loss.item(),
                        "train/entropy": entropy.item(),
                    }
                )
            if on_checkpoint is not None:
                on_checkpoint(self.num_timesteps)
        return self
