"""A DQN that never considers an illegal move: masked when acting and in its target.

For games with action masks (TicTacToe), where SB3's DQN has no masks. In one class, after
CleanRL's ``dqn.py``: an MLP Q-network over the flattened Dict observation (hint keys
included), a replay buffer that also keeps the next state's legal moves, a target network
copied every ``target_update_every`` frames, and ε falling linearly from ``epsilon_start``
to ``epsilon_end`` over ``exploration_fraction`` of the run.

- Acting: the argmax over legal moves; with probability ε, a legal move drawn uniformly.
- Target: Double DQN, the online network's argmax over the *legal* next moves valued by the
  target network; no bootstrap at a terminal state (nor from a state without a legal move).

The masks are the env's ``action_masks()`` (through ``VecEnv.env_method``, as sb3-contrib's
MaskablePPO reads them); the mask of a finished episode's last state is its final
``info["action_mask"]``. The defaults are the thesis's (36→128→9, Adam 5e-5, γ = 1); its
code used ``hidden=(64, 32)`` at 1e-4.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import VecEnv
from torch import nn
from torch.nn import functional as F

StepCallback = Callable[[int, list[dict[str, Any]]], None]
"""Called after every vector step with the frames so far and the step's infos."""

BoundaryCallback = Callable[[int], None]
"""Called with the frames so far wherever the agent's state is whole, so that the caller
may take a checkpoint (``state_dict``)."""

LOG_EVERY = 100
"""Updates between two ``on_update`` calls."""


@dataclass(frozen=True)
class DQNConfig:
    hidden: tuple[int, ...] = (128,)
    learning_rate: float = 5e-5
    gamma: float = 1.0
    buffer_size: int = 50_000
    batch_size: int = 64
    learning_starts: int = 1_000
    """Frames (all envs) before the first update."""
    train_every: int = 1
    """Vector steps between updates."""
    gradient_steps: int = 1
    """Gradient steps per update."""
    target_update_every: int = 1_000
    """Frames between two copies of the online network into the target network."""
    epsilon_start: float = 1.0
    epsilon_end: float = 0.05
    exploration_fraction: float = 0.5
    max_grad_norm: float = 10.0


# Observations -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Field:
    key: str
    size: int
    discrete: bool
    """A Discrete key enters one-hot (``size`` values); a Box key flattened."""


class Flattener:
    """A Dict observation as one float vector: its keys in order, Discrete ones one-hot."""

    def __init__(self, fields: Sequence[Field]) -> None:
        self.fields = tuple(fields)
        self.dim = sum(f.size for f in self.fields)

    @classmethod
    def for_space(cls, space: spaces.Dict, leave_out: Sequence[str] = ()) -> Flattener:
        """Every key of ``space`` but those in ``leave_out`` (a domain's wire-only keys)."""
        fields = []
        for key, sub in space.spaces.items():
            if key in leave_out:
                continue
            if isinstance(sub, spaces.Discrete):
                fields.append(Field(key, int(sub.n), discrete=True))
            elif isinstance(sub, spaces.Box):
                fields.append(Field(key, int(np.prod(sub.shape)), discrete=False))
            else:
                raise TypeError(f"the masked DQN takes Box and Discrete keys; {key} is {sub}")
        return cls(fields)

    def __call__(self, obs: Mapping[str, Any]) -> np.ndarray:
        """A batch of observations (each key with a leading batch axis) → (n, dim) floats."""
        parts = []
        for f in self.fields:
            value = np.asarray(obs[f.key])
            if f.discrete:
                parts.append(np.eye(f.size, dtype=np.float32)[value.reshape(-1).astype(np.int64)])
            else:
                parts.append(value.reshape(value.shape[0], -1).astype(np.float32))
        return np.concatenate(parts, axis=1)

    def one(self, obs: Mapping[str, Any]) -> np.ndarray:
        """One observation (no batch axis) → (dim,) floats."""
        row: np.ndarray = self({k: np.asarray(v)[None] for k, v in obs.items()})[0]
        return row

    def neutral(self) -> dict[str, np.ndarray]:
        """Zeros for Box keys, the last value for Discrete ones: the hint wrapper's "none"."""
        return {
            f.key: np.array(f.size - 1) if f.discrete else np.zeros(f.size, dtype=np.float32)
            for f in self.fields
        }


def q_network(in_dim: int, hidden: Sequence[int], n_actions: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    for width in hidden:
        layers += [nn.Linear(in_dim, width), nn.ReLU()]
        in_dim = width
    layers.append(nn.Linear(in_dim, n_actions))
    return nn.Sequential(*layers)


def masked_argmax(q: torch.Tensor, masks: torch.Tensor) -> torch.Tensor:
    """The best legal action of each row (0 for a row without any)."""
    return q.masked_fill(~masks, -torch.inf).argmax(dim=1)


# Replay -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Batch:
    obs: torch.Tensor
    actions: torch.Tensor
    rewards: torch.Tensor
    next_obs: torch.Tensor
    next_masks: torch.Tensor
    terminated: torch.Tensor


class ReplayBuffer:
    """A ring of transitions; each keeps the legal moves of its next state."""

    def __init__(self, size: int, obs_dim: int, n_actions: int) -> None:
        self.size = size
        self.obs = np.zeros((size, obs_dim), dtype=np.float32)
        self.next_obs = np.zeros((size, obs_dim), dtype=np.float32)
        self.actions = np.zeros(size, dtype=np.int64)
        self.rewards = np.zeros(size, dtype=np.float32)
        self.next_masks = np.zeros((size, n_actions), dtype=bool)
        self.terminated = np.zeros(size, dtype=np.float32)
        self.pos = 0
        self.full = False

    def __len__(self) -> int:
        return self.size if self.full else self.pos

    def add(
        self,
        obs: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        next_obs: np.ndarray,
        next_masks: np.ndarray,
        terminated: np.ndarray,
    ) -> None:
        for i in range(len(actions)):
            k = self.pos
            self.obs[k], self.next_obs[k] = obs[i], next_obs[i]
            self.actions[k], self.rewards[k] = actions[i], rewards[i]
            self.next_masks[k], self.terminated[k] = next_masks[i], terminated[i]
            self.pos = (self.pos + 1) % self.size
            self.full = self.full or self.pos == 0

    _ARRAYS = ("obs", "next_obs", "actions", "rewards", "next_masks", "terminated")

    def state_dict(self) -> dict[str, Any]:
        """The transitions stored so far (the filled part of the ring) and its position."""
        n = len(self)
        state: dict[str, Any] = {k: getattr(self, k)[:n] for k in self._ARRAYS}
        return state | {"pos": self.pos, "full": self.full}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        n = len(state["actions"])
        if n > self.size:
            raise ValueError(f"a replay buffer of {n} transitions does not fit in {self.size}")
        for k in self._ARRAYS:
            getattr(self, k)[:n] = state[k]
        self.pos, self.full = int(state["pos"]), bool(state["full"])

    def sample(self, n: int, rng: np.random.Generator) -> Batch:
        idx = rng.integers(len(self), size=n)
        return Batch(
            obs=torch.as_tensor(self.obs[idx]),
            actions=torch.as_tensor(self.actions[idx]),
            rewards=torch.as_tensor(self.rewards[idx]),
            next_obs=torch.as_tensor(self.next_obs[idx]),
            next_masks=torch.as_tensor(self.next_masks[idx]),
            terminated=torch.as_tensor(self.terminated[idx]),
        )


# The frozen greedy policy -------------------------------------------------------------------


class GreedyPolicy:
    """A frozen copy of the Q-network that plays the best legal move: a self-play opponent, a
    reference for hint evaluation. Missing observation keys (hints) take neutral values."""

    def __init__(self, net: nn.Module, flattener: Flattener) -> None:
        self.net = net.eval()
        self.flattener = flattener

    def q_values(self, obs: Mapping[str, Any]) -> np.ndarray:
        full = self.flattener.neutral() | dict(obs)
        with torch.no_grad():
            q = self.net(torch.as_tensor(self.flattener.one(full))[None])[0]
        values: np.ndarray = q.numpy()
        return values

    def act(self, obs: Mapping[str, Any], mask: np.ndarray) -> int:
        legal = np.asarray(mask, dtype=bool)
        if not legal.any():
            raise ValueError("no legal move to choose from")
        return int(np.where(legal, self.q_values(obs), -np.inf).argmax())

    def save(self, path: Path) -> None:
        torch.save(
            {
                "fields": [asdict(f) for f in self.flattener.fields],
                "state_dict": self.net.state_dict(),
            },
            path,
        )

    @classmethod
    def load(cls, path: Path) -> GreedyPolicy:
        saved = torch.load(path, map_location="cpu", weights_only=True)
        flattener = Flattener([Field(**f) for f in saved["fields"]])
        state: dict[str, torch.Tensor] = saved["state_dict"]
        weights = [state[k] for k in sorted(state, key=_layer_order) if k.endswith("weight")]
        hidden = [int(w.shape[0]) for w in weights[:-1]]
        net = q_network(flattener.dim, hidden, int(weights[-1].shape[0]))
        net.load_state_dict(state)
        return cls(net, flattener)


def _layer_order(key: str) -> int:
    return int(key.split(".")[0])


# The agent ----------------------------------------------------------------------------------


class MaskedDQN:
    def __init__(
        self,
        env: VecEnv,
        *,
        seed: int,
        config: DQNConfig = DQNConfig(),
        leave_out: Sequence[str] = (),
    ) -> None:
        """``leave_out``: observation keys the network does not read (the domain's
        ``wire_only_keys``)."""
        set_random_seed(seed)
        if not isinstance(env.observation_space, spaces.Dict):
            raise TypeError(f"the masked DQN needs a Dict observation, got {env.observation_space}")
        if not isinstance(env.action_space, spaces.Discrete):
            raise TypeError(f"the masked DQN needs Discrete actions, got {env.action_space}")
        self.env = env
        self.config = config
        self.n_actions = int(env.action_space.n)
        self.flatten = Flattener.for_space(env.observation_space, leave_out)
        self.q = q_network(self.flatten.dim, config.hidden, self.n_actions)
        self.target = q_network(self.flatten.dim, config.hidden, self.n_actions)
        self.target.load_state_dict(self.q.state_dict())
        self.optimizer = torch.optim.Adam(self.q.parameters(), lr=config.learning_rate)
        self.buffer = ReplayBuffer(config.buffer_size, self.flatten.dim, self.n_actions)
        self.rng = np.random.default_rng(seed)
        self.num_timesteps = 0
        self.updates = 0
        self.last_target_copy = 0
        """The frames at which the target network was last copied from the online one."""

    # Acting ---------------------------------------------------------------------------------

    def epsilon(self, total_timesteps: int) -> float:
        cfg = self.config
        duration = max(cfg.exploration_fraction * total_timesteps, 1.0)
        progress = min(self.num_timesteps / duration, 1.0)
        return cfg.epsilon_start + progress * (cfg.epsilon_end - cfg.epsilon_start)

    def act(self, x: np.ndarray, masks: np.ndarray, epsilon: float) -> np.ndarray:
        """ε-greedy over the legal moves of each row of ``x``."""
        with torch.no_grad():
            actions = masked_argmax(self.q(torch.as_tensor(x)), torch.as_tensor(masks)).numpy()
        for i in np.flatnonzero(self.rng.random(len(actions)) < epsilon):
            actions[i] = self.rng.choice(np.flatnonzero(masks[i]))
        return actions

    def predict(self, obs: Mapping[str, np.ndarray], action_masks: np.ndarray) -> np.ndarray:
        """The greedy legal action for a batch of observations."""
        return self.act(self.flatten(obs), np.asarray(action_masks, dtype=bool), epsilon=0.0)

    def frozen_policy(self) -> GreedyPolicy:
        copy = q_network(self.flatten.dim, self.config.hidden, self.n_actions)
        copy.load_state_dict(self.q.state_dict())
        return GreedyPolicy(copy, self.flatten)

    def save(self, path: Path) -> None:
        self.frozen_policy().save(path)

    def state_dict(self) -> dict[str, Any]:
        """All that learning goes on from, for a checkpoint: both networks, the optimiser,
        the replay buffer, the counters (ε follows from the frames) and the exploration RNG."""
        return {
            "q": self.q.state_dict(),
            "target": self.target.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "buffer": self.buffer.state_dict(),
            "num_timesteps": self.num_timesteps,
            "updates": self.updates,
            "last_target_copy": self.last_target_copy,
            "rng": self.rng.bit_generator.state,
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.q.load_state_dict(state["q"])
        self.target.load_state_dict(state["target"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.buffer.load_state_dict(state["buffer"])
        self.num_timesteps = int(state["num_timesteps"])
        self.updates = int(state["updates"])
        self.last_target_copy = int(state["last_target_copy"])
        self.rng.bit_generator.state = dict(state["rng"])

    # Learning -------------------------------------------------------------------------------

    def td_target(
        self,
        rewards: torch.Tensor,
        next_obs: torch.Tensor,
        next_masks: torch.Tensor,
        terminated: torch.Tensor,
    ) -> torch.Tensor:
        """r + γ·Q_target(s', argmax over legal a' of Q(s', a')), without bootstrap at the end."""
        with torch.no_grad():
            best = masked_argmax(self.q(next_obs), next_masks)
            value = self.target(next_obs).gather(1, best[:, None]).squeeze(1)
            bootstrap = (1.0 - terminated) * next_masks.any(dim=1).float()
            target: torch.Tensor = rewards + self.config.gamma * bootstrap * value
            return target

    def update(self, batch: Batch) -> float:
        target = self.td_target(batch.rewards, batch.next_obs, batch.next_masks, batch.terminated)
        q = self.q(batch.obs).gather(1, batch.actions[:, None]).squeeze(1)
        loss = F.smooth_l1_loss(q, target)
        self.optimizer.zero_grad()
        loss.backward()  # type: ignore[no-untyped-call]
        nn.utils.clip_grad_norm_(self.q.parameters(), self.config.max_grad_norm)
        self.optimizer.step()
        self.updates += 1
        return float(loss.item())

    def _masks(self) -> np.ndarray:
        return np.stack(self.env.env_method("action_masks")).astype(bool)

    def learn(
        self,
        total_timesteps: int,
        on_step: StepCallback | None = None,
        on_update: Callable[[dict[str, float]], None] | None = None,
        on_checkpoint: BoundaryCallback | None = None,
    ) -> MaskedDQN:
        """Trains until ``total_timesteps`` frames (counting those of an earlier call or a
        checkpoint's). ``on_checkpoint`` is called after every vector step and its update,
        where ``state_dict`` holds all of it."""
        cfg = self.config
        obs = self.env.reset()
        assert isinstance(obs, dict)
        masks = self._masks()
        # From the frames, not from this call's start: a resumed run updates at the same
        # vector steps as an uninterrupted one.
        vector_steps = self.num_timesteps // self.env.num_envs
        losses: list[float] = []
        while self.num_timesteps < total_timesteps:
            epsilon = self.epsilon(total_timesteps)
            x = self.flatten(obs)
            actions = self.act(x, masks, epsilon)
            next_obs, rewards, dones, infos = self.env.step(actions)
            assert isinstance(next_obs, dict)
            next_masks = self._masks()
            # A finished env has already reset: its transition ends in the terminal state.
            stored_next, stored_masks = self.flatten(next_obs), next_masks.copy()
            terminated = np.zeros(len(dones), dtype=np.float32)
            for i in np.flatnonzero(dones):
                stored_next[i] = self.flatten.one(infos[i]["terminal_observation"])
                final_mask = infos[i].get("action_mask")
                stored_masks[i] = (
                    np.zeros(self.n_actions, dtype=bool) if final_mask is None else final_mask
                )
                terminated[i] = 0.0 if infos[i].get("TimeLimit.truncated", False) else 1.0
            self.buffer.add(x, actions, rewards, stored_next, stored_masks, terminated)
            obs, masks = next_obs, next_masks
            self.num_timesteps += self.env.num_envs
            vector_steps += 1
            if on_step is not None:
                on_step(self.num_timesteps, list(infos))
            if self.num_timesteps >= cfg.learning_starts and vector_steps % cfg.train_every == 0:
                for _ in range(cfg.gradient_steps):
                    losses.append(self.update(self.buffer.sample(cfg.batch_size, self.rng)))
                if on_update is not None and len(losses) >= LOG_EVERY:
                    on_update({"train/loss": float(np.mean(losses)), "train/epsilon": epsilon})
                    losses.clear()
            if self.num_timesteps - self.last_target_copy >= cfg.target_update_every:
                self.target.load_state_dict(self.q.state_dict())
                self.last_target_copy = self.num_timesteps
            if on_checkpoint is not None:
                on_checkpoint(self.num_timesteps)
        return self
