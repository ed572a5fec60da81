"""PPO in one file, in the manner of CleanRL, trained with hints through Gymnasium's vector API.

The algorithm is PPO as Schulman et al. (2017) state it and as CleanRL's single-file
``ppo.py`` lays it out: roll out ``num_steps`` steps in each of ``num_envs`` envs, compute
advantages with GAE, then take ``update_epochs`` passes of minibatch updates of the clipped
surrogate objective with a value loss and an entropy bonus. Written here from that
description, not copied. The only hintrl parts are the env and the hints: the envs come
from hintrl's Minigrid domain and ``HintVectorObservation`` adds the hint and its
availability bit to each observation, which the policy reads like any other input.

    python examples/cleanrl_ppo.py                       # the BabyAI bot's hints (the oracle)
    python examples/cleanrl_ppo.py --hints none          # the same PPO without hints
    python examples/cleanrl_ppo.py --hints server --server http://127.0.0.1:8000

``--help`` lists every argument.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import torch
import tyro
from gymnasium.vector import AutoresetMode, VectorEnv
from torch import nn
from torch.distributions import Categorical

from rl_trainer.core.client import HintClient
from rl_trainer.core.gym_vector import HintVectorObservation, make_vector_env
from rl_trainer.core.hint_sources import HintProvider, OracleHints, ServerHints
from rl_trainer.domains import get_domain
from rl_trainer.domains.minigrid import view_cnn


@dataclass(frozen=True)
class Args:
    env_id: str = "BabyAI-GoToObj-v0"
    """The BabyAI or Minigrid level."""
    hints: Literal["oracle", "server", "none"] = "oracle"
    """Where hints come from: the BabyAI bot, a hint server (``--server``), or none."""
    server: str = "http://127.0.0.1:8000"
    """The hint server's URL, with ``--hints server``."""
    hint_every: int = 1
    """Ask for a hint at every k-th step of an episode (the others show none)."""
    seed: int = 1
    """Seeds the envs, torch and the minibatch order."""
    total_timesteps: int = 50_000
    """Frames to train for, over all envs."""
    learning_rate: float = 1e-3
    """Adam's step size."""
    anneal_lr: bool = True
    """Decay the step size linearly to 0 over the run."""
    num_envs: int = 8
    """Envs stepped together."""
    num_steps: int = 128
    """Steps per env in each rollout."""
    gamma: float = 0.99
    """The discount."""
    gae_lambda: float = 0.95
    """GAE's lambda."""
    num_minibatches: int = 4
    """Minibatches per epoch."""
    update_epochs: int = 4
    """Passes over each rollout."""
    norm_adv: bool = True
    """Normalise the advantages within each minibatch."""
    clip_coef: float = 0.2
    """The surrogate's clipping range."""
    clip_vloss: bool = True
    """Clip the value loss as the policy's is clipped."""
    ent_coef: float = 0.01
    """The entropy bonus's weight."""
    vf_coef: float = 0.5
    """The value loss's weight."""
    max_grad_norm: float = 0.5
    """Clip the gradient to this norm."""
    target_kl: float | None = None
    """Stop a rollout's epochs early past this approximate KL (None: never)."""
    torch_threads: int = 1
    """Torch's CPU threads (a small network gains nothing from more)."""
    log_every: int = 5
    """Print a progress line every this many rollouts (0: never)."""

    @property
    def batch_size(self) -> int:
        return self.num_envs * self.num_steps

    @property
    def minibatch_size(self) -> int:
        return self.batch_size // self.num_minibatches

    @property
    def iterations(self) -> int:
        return max(1, self.total_timesteps // self.batch_size)


def make_envs(args: Args) -> VectorEnv:
    """Minigrid envs from hintrl's domain, with the hint keys unless ``--hints none``.

    SAME_STEP autoreset: the observation after an episode's end is the next episode's
    first, as PPO's rollout below expects (a done flag cuts the returns there).
    """
    domain = get_domain("minigrid")
    envs = make_vector_env(
        domain,
        args.env_id,
        args.num_envs,
        oracle=args.hints == "oracle",
        autoreset_mode=AutoresetMode.SAME_STEP,
    )
    if args.hints == "none":
        return envs
    provider: HintProvider
    if args.hints == "oracle":
        provider = OracleHints(domain.actions)
    else:
        provider = ServerHints(HintClient(args.server), options={}, deadline_ms=None)
    return HintVectorObservation(envs, provider, domain=domain, hint_every=args.hint_every)


def layer(inputs: int, outputs: int, std: float = float(np.sqrt(2))) -> nn.Linear:
    """A linear layer with orthogonal weights and zero biases (PPO's usual init)."""
    linear = nn.Linear(inputs, outputs)
    nn.init.orthogonal_(linear.weight, std)
    nn.init.zeros_(linear.bias)
    return linear


class Agent(nn.Module):
    """The small CNN of BabyAI's agents over Minigrid's 7×7 view (hintrl's Minigrid policies
    use it too), the direction one-hot, and the hint keys when present; then an actor and
    a critic."""

    def __init__(self, n_actions: int, hinted: bool) -> None:
        super().__init__()
        self.hinted = hinted
        self.cnn = view_cnn(channels=3)  # the BabyAI agents' small CNN: 64 features
        features = 64 + 4 + (n_actions + 1 if hinted else 0)
        self.actor = nn.Sequential(layer(features, 64), nn.Tanh(), layer(64, n_actions, std=0.01))
        self.critic = nn.Sequential(layer(features, 64), nn.Tanh(), layer(64, 1, std=1.0))

    def features(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        image = obs["image"].float().permute(0, 3, 1, 2)
        parts = [self.cnn(image), nn.functional.one_hot(obs["direction"].long(), 4).float()]
        if self.hinted:
            parts += [obs["hint"].float(), obs["hint_available"].float()]
        return torch.cat(parts, dim=1)

    def value(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        value: torch.Tensor = self.critic(self.features(obs)).squeeze(-1)
        return value

    def act(
        self, obs: dict[str, torch.Tensor], action: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """An action (sampled unless given), its log-probability, the entropy, the value."""
        x = self.features(obs)
        policy = Categorical(logits=self.actor(x))
        # torch's distributions and backward() carry no annotations: hence the ignores.
        if action is None:
            action = policy.sample()  # type: ignore[no-untyped-call]
        logprob = policy.log_prob(action)  # type: ignore[no-untyped-call]
        entropy = policy.entropy()  # type: ignore[no-untyped-call]
        return action, logprob, entropy, self.critic(x).squeeze(-1)


KEYS = ("image", "direction", "hint", "hint_available")


def as_tensors(obs: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
    return {k: torch.as_tensor(np.asarray(obs[k])) for k in KEYS if k in obs}


def train(args: Args) -> list[tuple[int, bool]]:
    """Trains PPO; returns each finished episode's (frames so far, success)."""
    torch.set_num_threads(args.torch_threads)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    envs = make_envs(args)
    n_actions = int(envs.single_action_space.n)  # type: ignore[attr-defined]
    agent = Agent(n_actions, hinted=args.hints != "none")
    optimizer = torch.optim.Adam(agent.parameters(), lr=args.learning_rate, eps=1e-5)

    # The rollout's storage: one tensor per observation key, steps × envs.
    first, _ = envs.reset(seed=args.seed)
    next_obs = as_tensors(first)
    rollout = {
        k: torch.zeros((args.num_steps, *v.shape), dtype=v.dtype) for k, v in next_obs.items()
    }
    actions = torch.zeros((args.num_steps, args.num_envs), dtype=torch.long)
    logprobs = torch.zeros((args.num_steps, args.num_envs))
    rewards = torch.zeros((args.num_steps, args.num_envs))
    dones = torch.zeros((args.num_steps, args.num_envs))
    values = torch.zeros((args.num_steps, args.num_envs))
    next_done = torch.zeros(args.num_envs)

    episodes: list[tuple[int, bool]] = []
    frames, started = 0, time.perf_counter()
    for iteration in range(1, args.iterations + 1):
        if args.anneal_lr:
            share_left = 1.0 - (iteration - 1) / args.iterations
            optimizer.param_groups[0]["lr"] = share_left * args.learning_rate

        # 1. Roll out the current policy.
        for step in range(args.num_steps):
            frames += args.num_envs
            for k, v in next_obs.items():
                rollout[k][step] = v
            dones[step] = next_done
            with torch.no_grad():
                action, logprob, _, value = agent.act(next_obs)
            actions[step], logprobs[step], values[step] = action, logprob, value
            obs, reward, terminated, truncated, infos = envs.step(action.numpy())
            ended = np.logical_or(terminated, truncated)
            rewards[step] = torch.as_tensor(reward, dtype=torch.float32)
            next_obs, next_done = as_tensors(obs), torch.as_tensor(ended, dtype=torch.float32)
            for i in np.flatnonzero(ended):
                episodes.append((frames, bool(infos["final_info"]["is_success"][i])))

        # 2. Advantages by GAE, bootstrapped from the value of the state after the rollout.
        with torch.no_grad():
            next_value = agent.value(next_obs)
            advantages = torch.zeros_like(rewards)
            running = torch.zeros(args.num_envs)
            for t in reversed(range(args.num_steps)):
                after_value = next_value if t == args.num_steps - 1 else values[t + 1]
                after_done = next_done if t == args.num_steps - 1 else dones[t + 1]
                alive = 1.0 - after_done
                delta = rewards[t] + args.gamma * after_value * alive - values[t]
                running = delta + args.gamma * args.gae_lambda * alive * running
                advantages[t] = running
            returns = advantages + values

        # 3. Epochs of minibatch updates of the clipped objective.
        flat = {k: v.reshape(args.batch_size, *v.shape[2:]) for k, v in rollout.items()}
        b_actions, b_logprobs = actions.reshape(-1), logprobs.reshape(-1)
        b_advantages, b_returns, b_values = (
            advantages.reshape(-1),
            returns.reshape(-1),
            values.reshape(-1),
        )
        for _ in range(args.update_epochs):
            order = rng.permutation(args.batch_size)
            kl = 0.0
            for start in range(0, args.batch_size, args.minibatch_size):
                mb = torch.as_tensor(order[start : start + args.minibatch_size])
                _, new_logprob, entropy, new_value = agent.act(
                    {k: v[mb] for k, v in flat.items()}, b_actions[mb]
                )
                log_ratio = new_logprob - b_logprobs[mb]
                ratio = log_ratio.exp()
                with torch.no_grad():
                    kl = float(((ratio - 1) - log_ratio).mean())  # the low-variance estimate
                adv = b_advantages[mb]
                if args.norm_adv:
                    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                clipped_ratio = torch.clamp(ratio, 1 - args.clip_coef, 1 + args.clip_coef)
                policy_loss = torch.max(-adv * ratio, -adv * clipped_ratio).mean()
                if args.clip_vloss:
                    clipped_value = b_values[mb] + torch.clamp(
                        new_value - b_values[mb], -args.clip_coef, args.clip_coef
                    )
                    value_loss = (
                        0.5
                        * torch.max(
                            (new_value - b_returns[mb]) ** 2, (clipped_value - b_returns[mb]) ** 2
                        ).mean()
                    )
                else:
                    value_loss = 0.5 * ((new_value - b_returns[mb]) ** 2).mean()
                loss = policy_loss - args.ent_coef * entropy.mean() + args.vf_coef * value_loss
                optimizer.zero_grad()
                loss.backward()  # type: ignore[no-untyped-call]
                nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
                optimizer.step()
            if args.target_kl is not None and kl > args.target_kl:
                break

        if args.log_every and iteration % args.log_every == 0:
            recent = [s for _, s in episodes[-100:]]
            rate = sum(recent) / len(recent) if recent else 0.0
            fps = frames / (time.perf_counter() - started)
            print(f"frames {frames:>7}  success (last 100) {rate:.2f}  {fps:.0f} frames/s")
    envs.close()
    return episodes


def success_rate(episodes: list[tuple[int, bool]], after: int = 0) -> float:
    """The success rate of the episodes that ended after ``after`` frames."""
    later = [success for frames, success in episodes if frames > after]
    return sum(later) / len(later) if later else 0.0


def main(argv: Any = None) -> None:
    args = tyro.cli(Args, args=argv)
    episodes = train(args)
    half = args.iterations * args.batch_size // 2
    print(
        f"{len(episodes)} episodes; success in the second half of the run: "
        f"{success_rate(episodes, after=half):.2f}"
    )


if __name__ == "__main__":
    main()
