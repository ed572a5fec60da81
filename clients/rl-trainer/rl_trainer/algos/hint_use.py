"""How the agent takes a hint (``--hint-use``): as an observation, as a prior, as a teacher.

- ``observation`` (the thesis's): the hint and its availability bit are in the observation
  (``rl_trainer.core.wrappers.HintObservation``) and nothing else changes. The network must learn
  to read them before they help, and PPO's first policy is uniform, so at small budgets the
  hint barely changes learning (docs/results.md).
- ``prior``: the hint also enters the action logits, ``logits += g(s) · onehot(hint)``, where
  a hint is available. ``g`` is a learned trust, initialised so that the first (uniform)
  policy follows an available hint with probability ``follow`` (``g0 = log(follow·(K−1) /
  (1−follow))``) and reparametrised as ``g0 + speed·w`` (``w`` starting at 0): Adam moves
  a parameter by about the learning rate per step, so an unscaled trust could not learn to
  distrust a bad source within a CPU budget (issue 26's feasibility check). ``gate="state"``
  adds a linear function of the actor's latent to ``w``, a trust that depends on the state.
  Masks apply after the prior (MaskablePPO), since they act on the distribution.
- ``kickstart`` (Schmitt et al. 2018): after each update, an auxiliary cross-entropy
  ``λ_t · −log π(hint | s)`` over the rollout's hinted steps, in the algorithm's own
  minibatches and epochs, with ``λ_t`` decaying linearly from ``λ0`` to 0 over a share of
  the budget, so that the student can outgrow a wrong teacher. The policy in that loss sees
  the state with the hint withheld (the neutral hint): with the hint in view, copying it is
  the cheapest way to lower the loss, and the student learns nothing of the task (oracle
  f=1 on PickupLoc at 100,000 frames: 100% hinted success, 3% with the hints withheld). A
  pass of its own, after SB3's ``train()``, so that SB3's loss is untouched (no fork of its
  update).

- ``prior+kickstart``: both; the prior acts on the hint at once, the teacher's loss teaches
  the hint-free policy (the one that acts wherever no hint is shown) what the hints know.

``follow`` is the first policy's follow probability over all the actions: with ``L`` legal
actions of ``K`` (TicTacToe), it comes out higher. A prior model saves and loads as a whole
(``model.save``, ``PPO.load``); its policy alone does not (``policy.save`` cannot pickle the
factory-made classes).

All read the hint from the observation's ``hint`` key (the onehot or index encoding), so
where no hint is available none changes the policy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from gymnasium import spaces

if TYPE_CHECKING:
    import torch as th
    from torch import nn

HintUse = Literal["observation", "prior", "kickstart", "prior+kickstart"]
Gate = Literal["scalar", "state"]
PRIOR_ENCODINGS = ("onehot", "index")
"""The hint encodings a prior and a teacher can read the hinted action from."""


def initial_trust(follow: float, n_actions: int) -> float:
    """The logit bonus with which a uniform policy over ``n_actions`` takes the hinted action
    with probability ``follow``: ``e^g / (e^g + K − 1) = follow``.

    >>> round(initial_trust(0.5, 7), 4)  # log 6
    1.7918
    >>> abs(initial_trust(1 / 7, 7))  # chance: no bonus
    0.0
    """
    if not 0 < follow < 1:
        raise ValueError(f"the initial follow probability must be in (0, 1), got {follow}")
    return round(math.log(follow * (n_actions - 1) / (1 - follow)), 12)


def hint_onehot(observations: dict[str, th.Tensor], n_actions: int) -> th.Tensor:
    """The shown hint as a one-hot row per observation (zeros where none is available).

    Works on SB3's preprocessed observations (an index hint is one-hot over ``K + 1``, the
    last meaning none) and on raw ones (an index as a float).
    """
    import torch as th

    hint = observations["hint"]
    hint = hint.reshape(hint.shape[0], -1)  # a buffer's Discrete hint, one-hot: (B, 1, K+1)
    if hint.shape[-1] == 1:  # a raw index, K meaning none
        index = hint.reshape(-1).long()
        hint = th.nn.functional.one_hot(index.clamp(max=n_actions), n_actions + 1).float()
    onehot = hint[:, :n_actions]
    return onehot * observations["hint_available"].reshape(-1, 1)


def _features_with_hint_class() -> type[Any]:
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

    class FeaturesWithHint(BaseFeaturesExtractor):
        """A domain's features extractor, with the shown hint's one-hot appended, so that
        the hint reaches the action head on every path through an SB3 policy."""

        def __init__(
            self,
            observation_space: spaces.Dict,
            inner_class: type[Any],
            n_actions: int,
            inner_kwargs: dict[str, Any] | None = None,
        ) -> None:
            inner = inner_class(observation_space, **(inner_kwargs or {}))
            super().__init__(observation_space, inner.features_dim + n_actions)
            self.inner = inner
            self.n_actions = n_actions

        def forward(self, observations: dict[str, th.Tensor]) -> th.Tensor:
            import torch as th

            hint = hint_onehot(observations, self.n_actions)
            return th.cat([self.inner(observations), hint], dim=1)

    return FeaturesWithHint


def _prior_modules() -> tuple[type[Any], type[Any]]:
    import torch as th
    from torch import nn

    class HintPassing(nn.Module):
        """An SB3 ``MlpExtractor`` over the features but their last ``n_actions`` (the
        hint), which pass through to the actor's latent untouched; the critic never sees
        them twice (the domain's features already hold the observation's hint)."""

        def __init__(self, inner: Any, n_actions: int) -> None:
            super().__init__()
            self.inner = inner
            self.n_actions = n_actions
            self.latent_dim_pi: int = inner.latent_dim_pi + n_actions
            self.latent_dim_vf: int = inner.latent_dim_vf

        def forward(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
            return self.forward_actor(features), self.forward_critic(features)

        def forward_actor(self, features: th.Tensor) -> th.Tensor:
            body, hint = features[:, : -self.n_actions], features[:, -self.n_actions :]
            return th.cat([self.inner.forward_actor(body), hint], dim=1)

        def forward_critic(self, features: th.Tensor) -> th.Tensor:
            critic: th.Tensor = self.inner.forward_critic(features[:, : -self.n_actions])
            return critic

    class PriorHead(nn.Module):
        """``logits = W·latent + g(s)·hint`` with ``g(s) = h·g0 + speed·(w + gate(latent)/d)``
        (``d`` the latent's width), at least ``floor`` when one is given,
        ``h`` the head start's share left (1 unless ``--prior-decay``: ``PriorHeadStart``
        lowers it as frames go by, or hinted steps, counted in ``hinted_steps``)."""

        def __init__(
            self,
            latent_dim: int,
            n_actions: int,
            trust0: float,
            speed: float,
            gate: Gate,
            floor: float | None = None,
        ) -> None:
            super().__init__()
            self.n_actions = n_actions
            self.logits = nn.Linear(latent_dim, n_actions)
            nn.init.orthogonal_(self.logits.weight, gain=0.01)  # SB3's action_net init
            nn.init.zeros_(self.logits.bias)
            self.trust0 = trust0
            self.speed = speed
            self.floor = floor
            self.w = nn.Parameter(th.zeros(()))
            # Buffers: saved with the model (and a run's checkpoints), so that a loaded or
            # resumed one acts and goes on as it was left.
            self.head_start: th.Tensor
            self.hinted_steps: th.Tensor
            self.register_buffer("head_start", th.ones(()))
            self.register_buffer("hinted_steps", th.zeros((), dtype=th.float64))
            self.gate: nn.Linear | None = None
            if gate == "state":
                self.gate = nn.Linear(latent_dim, 1)
                nn.init.zeros_(self.gate.weight)
                nn.init.zeros_(self.gate.bias)

        def trust(self, latent: th.Tensor) -> th.Tensor:
            """``g(s)`` per row of ``latent`` (the actor's latent, without the hint)."""
            w = self.w.expand(latent.shape[0])
            if self.gate is not None:
                # detached: the speed-scaled gate must not shake the shared features. Over
                # its width: Adam moves each of its weights about as far a step as the
                # scalar ``w``, so the sum of them would move the trust width times faster.
                gate = self.gate(latent.detach()).squeeze(-1) / self.gate.in_features
                w = w + gate
            trust: th.Tensor = self.head_start * self.trust0 + self.speed * w
            if self.floor is not None:
                # A source learnt down to the floor is ignored, not followed against; but
                # the trust may rise from it again (a clamp would have no gradient there).
                trust = floored(trust, self.floor)
            return trust

        def forward(self, latent_with_hint: th.Tensor) -> th.Tensor:
            latent = latent_with_hint[:, : -self.n_actions]
            hint = latent_with_hint[:, -self.n_actions :]
            logits: th.Tensor = self.logits(latent) + self.trust(latent).unsqueeze(-1) * hint
            return logits

    class Floor(th.autograd.Function):
        """``max(x, floor)``, whose gradient at the floor passes when it would raise ``x``
        (gradient descent moves against it: a negative gradient) and stops when it would
        lower ``x`` further."""

        @staticmethod
        def forward(ctx: Any, x: th.Tensor, floor: float) -> th.Tensor:
            ctx.save_for_backward(x)
            ctx.floor = floor
            return x.clamp(min=floor)

        @staticmethod
        def backward(ctx: Any, grad: th.Tensor) -> tuple[th.Tensor, None]:
            (x,) = ctx.saved_tensors
            passes = (x > ctx.floor) | (grad < 0)
            return grad * passes, None

    def floored(x: th.Tensor, floor: float) -> th.Tensor:
        out: th.Tensor = Floor.apply(x, floor)  # type: ignore[no-untyped-call]
        return out

    return HintPassing, PriorHead


def prior_policy_class(base: type[Any]) -> type[Any]:
    """``base`` (an SB3 or sb3-contrib actor-critic policy class) with the hint prior: its
    features extractor is wrapped by ``FeaturesWithHint``, its MLP passes the hint through,
    and its action net is a ``PriorHead``. Keyword arguments ``n_actions``, ``follow``,
    ``speed`` and ``gate`` configure it."""
    hint_passing, prior_head = _prior_modules()
    features_with_hint = _features_with_hint_class()

    class HintPriorPolicy(base):  # type: ignore[misc]
        def __init__(
            self,
            *args: Any,
            n_actions: int,
            follow: float = 0.5,
            speed: float = 50.0,
            gate: Gate = "scalar",
            floor: float | None = None,
            **kwargs: Any,
        ) -> None:
            self.n_hint_actions = n_actions
            self.prior_settings = (initial_trust(follow, n_actions), speed, gate, floor)
            from stable_baselines3.common.torch_layers import CombinedExtractor

            inner = kwargs.pop("features_extractor_class", CombinedExtractor)
            kwargs["features_extractor_kwargs"] = {
                "inner_class": inner,
                "n_actions": n_actions,
                "inner_kwargs": kwargs.pop("features_extractor_kwargs", None) or {},
            }
            super().__init__(*args, features_extractor_class=features_with_hint, **kwargs)

        def _build_mlp_extractor(self) -> None:
            # The MLP's input is the features without the hint, which passes through.
            self.features_dim -= self.n_hint_actions
            super()._build_mlp_extractor()
            self.features_dim += self.n_hint_actions
            inner: Any = getattr(self, "mlp_extractor")  # noqa: B009  (made by super())
            self.mlp_extractor = hint_passing(inner, self.n_hint_actions)

        def _build(self, lr_schedule: Any) -> None:
            super()._build(lr_schedule)
            trust0, speed, gate, floor = self.prior_settings
            passing: Any = self.mlp_extractor
            latent_dim = passing.latent_dim_pi - self.n_hint_actions
            self.action_net = prior_head(
                latent_dim, self.n_hint_actions, trust0, speed, gate, floor
            )
            # The optimiser was made over the replaced head's parameters.
            self.optimizer = self.optimizer_class(
                self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs
            )

        def hint_trust(self, observations: dict[str, th.Tensor]) -> th.Tensor:
            """``g(s)`` for a batch of observations (for logs and tests)."""
            from stable_baselines3.common.policies import BaseModel

            # BaseModel's: the actor-critic's own returns a pair without a shared extractor
            features = BaseModel.extract_features(self, observations, self.pi_features_extractor)
            latent = self.mlp_extractor.forward_actor(features)
            return self.action_net.trust(latent[:, : -self.n_hint_actions])  # type: ignore[no-any-return]

    HintPriorPolicy.__name__ = HintPriorPolicy.__qualname__ = f"HintPrior{base.__name__}"
    return HintPriorPolicy


Teacher = Literal["hint", "self"]
"""Whom the kickstart's student (the policy on the hint-free view) learns from: ``hint``, the
hinted action itself (a cross-entropy towards it), or ``self``, the agent's own policy with
the hint in view (a cross-entropy towards its distribution, held fixed): self-distillation,
which already weighs the hint by what following it returned, so a sometimes-wrong source
teaches less of its errors."""


@dataclass(frozen=True)
class KickstartSchedule:
    """``λ_t``: from ``weight`` at the first frame down to ``floor`` at ``decay`` of the
    budget, linearly, then ``floor``.

    >>> s = KickstartSchedule(weight=2.0, decay=0.5)
    >>> [s.at(p) for p in (0.0, 0.25, 0.5, 0.9)]
    [2.0, 1.0, 0.0, 0.0]
    >>> [round(LLM4TEACH.at(p), 3) for p in (0.0, 0.5, 1.0)]
    [10.0, 5.05, 0.1]
    """

    weight: float = 1.0
    """λ0, the weight at the first update."""
    decay: float = 0.5
    """The share of the budget over which it falls to ``floor`` (0: no kickstart at all)."""
    floor: float = 0.0
    """The least weight, kept once the fall is done."""

    def at(self, progress: float) -> float:
        """The weight at ``progress``, the share of the budget done (0 to 1)."""
        if self.decay <= 0:
            return 0.0
        return max(self.floor, self.weight - (self.weight - self.floor) * progress / self.decay)


LLM4TEACH = KickstartSchedule(weight=10.0, decay=1.0, floor=0.1)
"""LLM4Teach's teacher weight (arXiv 2311.13373): 10, falling to a floor of 0.1. It falls by
0.005 an iteration there, a rate tied to its iteration count; here the fall spans the
budget, so that the floor is reached at the last frame whatever the budget."""


def kickstart_class(base: type[Any]) -> type[Any]:
    """``base`` (SB3's PPO or A2C, or sb3-contrib's MaskablePPO) with the kickstart pass
    after each update. Keyword arguments ``kickstart`` (a ``KickstartSchedule``),
    ``n_hint_actions`` and ``teacher`` configure it."""

    class Kickstarted(base):  # type: ignore[misc]
        def __init__(
            self,
            *args: Any,
            # defaults, so that SB3's load() (which passes neither) can build one; it then
            # restores the saved values
            kickstart: KickstartSchedule | None = None,
            n_hint_actions: int = 0,
            teacher: Teacher = "hint",
            **kwargs: Any,
        ) -> None:
            kickstart = kickstart or KickstartSchedule(decay=0.0)
            self.kickstart = kickstart
            self.n_hint_actions = n_hint_actions
            self.kickstart_teacher = teacher
            self.kickstart_weight = kickstart.at(0.0)
            super().__init__(*args, **kwargs)

        def train(self) -> None:
            super().train()
            progress = self.num_timesteps / max(self._total_timesteps, 1)
            self.kickstart_weight = self.kickstart.at(progress)
            self.logger.record("kickstart/weight", self.kickstart_weight)
            if self.kickstart_weight > 0:
                loss = kickstart_pass(
                    self, self.kickstart_weight, self.n_hint_actions, self.kickstart_teacher
                )
                if loss is not None:
                    self.logger.record("kickstart/cross_entropy", loss)

    Kickstarted.__name__ = Kickstarted.__qualname__ = f"Kickstarted{base.__name__}"
    return Kickstarted


def withheld(observations: dict[str, th.Tensor], n_actions: int) -> dict[str, th.Tensor]:
    """Raw observations with the neutral hint instead of the shown one (an index hint reads
    ``n_actions``, a one-hot zeros)."""
    import torch as th

    out = dict(observations)
    hint = observations["hint"]
    raw_index = hint.dim() == 1 or hint.shape[-1] == 1  # onehot: (B, K), K > 1
    out["hint"] = th.full_like(hint, n_actions) if raw_index else th.zeros_like(hint)
    out["hint_available"] = th.zeros_like(observations["hint_available"])
    return out


def trust_parameters(policy: nn.Module) -> list[th.Tensor]:
    """The prior's trust (``w`` and the gate's weights); none without a prior."""
    head = getattr(policy, "action_net", None)
    if head is None or not hasattr(head, "trust0"):
        return []
    gate = [] if head.gate is None else list(head.gate.parameters())
    return [head.w, *gate]


def kickstart_pass(
    model: Any, weight: float, n_actions: int, teacher: Teacher = "hint"
) -> float | None:
    """``weight · −log π(hint | s without the hint)`` over the rollout buffer's hinted steps
    (with ``teacher="self"``, ``weight · −Σ_a π(a | s, hint) log π(a | s without the
    hint)``, the hinted policy held fixed), in the model's minibatches and epochs (PPO's;
    A2C's one batch); the mean cross-entropy, or None when no step was hinted."""
    import torch as th

    policy = model.policy
    batch_size = getattr(model, "batch_size", None)  # PPO's; A2C takes the whole rollout
    epochs = getattr(model, "n_epochs", 1)  # as many passes as the algorithm's own update
    masked = hasattr(model.rollout_buffer, "action_masks")
    losses: list[float] = []
    batches = (b for _ in range(epochs) for b in model.rollout_buffer.get(batch_size))
    for batch in batches:
        hint = hint_onehot(batch.observations, n_actions)
        hinted = hint.sum(dim=1) > 0
        if masked:  # a held or served hint may be illegal here: it teaches nothing
            hinted &= (hint * batch.action_masks).sum(dim=1) > 0
        if not bool(hinted.any()):
            continue
        shown = {k: v[hinted] for k, v in batch.observations.items()}
        observations = withheld(shown, n_actions)
        extra = {"action_masks": batch.action_masks[hinted]} if masked else {}
        if teacher == "self":
            with th.no_grad():
                target = policy.get_distribution(shown, **extra).distribution.probs
            student = policy.get_distribution(observations, **extra).distribution.logits
            log_probs = th.log_softmax(student, dim=-1)
            cross_entropy = -(target * log_probs).sum(dim=-1).mean()
        else:
            actions = hint[hinted].argmax(dim=1)
            _, log_prob, _ = policy.evaluate_actions(observations, actions, **extra)
            cross_entropy = -log_prob.mean()
        policy.optimizer.zero_grad()
        (weight * cross_entropy).backward()
        for parameter in trust_parameters(policy):
            # Its gradient here is exactly 0 (the hint is withheld), but Adam would still
            # step it along its momentum: None leaves it alone.
            parameter.grad = None
        th.nn.utils.clip_grad_norm_(policy.parameters(), model.max_grad_norm)
        policy.optimizer.step()
        losses.append(float(cross_entropy.item()))
    return float(np.mean(losses)) if losses else None


def check_hint_use(
    hint_use: HintUse,
    algo: str,
    hint_encoding: str,
    hints: str,
    *,
    follow: float = 0.5,
    kickstart_weight: float = 1.0,
    kickstart_decay: float = 0.5,
    prior_decay: float = 0.0,
) -> None:
    """Refuse, before a run starts, a mode the algorithm or the hint encoding cannot take."""
    if hint_use == "observation" or hints == "none":
        return
    if algo not in ("ppo", "a2c"):
        raise ValueError(
            f"--hint-use {hint_use} is for ppo and a2c (MaskablePPO too); --algo {algo} "
            "takes the hint as an observation only"
        )
    if hint_encoding not in PRIOR_ENCODINGS:
        raise ValueError(
            f"--hint-use {hint_use} reads the hinted action from the onehot or index "
            f"encoding, not {hint_encoding!r}"
        )
    if not 0 < follow < 1:
        raise ValueError(f"--prior-follow must be in (0, 1), got {follow}")
    if kickstart_weight < 0 or kickstart_decay < 0 or prior_decay < 0:
        raise ValueError(
            "--kickstart-weight, --kickstart-decay and --prior-decay must be at least 0"
        )


def hint_modules(policy: nn.Module | None) -> dict[str, float]:
    """The prior's trust parameters, for the run's summary (empty without a prior)."""
    head = getattr(policy, "action_net", None)
    if head is None or not hasattr(head, "trust0"):
        return {}
    return {
        "trust0": head.trust0,
        "speed": head.speed,
        "w": float(head.w.item()),
        "head_start": float(head.head_start.item()),
        "hinted_steps": int(head.hinted_steps.item()),
    }
