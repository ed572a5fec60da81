"""When a hint is asked for: the cadence, the schedule and the hint probability.

The wrapper asks ``HintSchedule.due`` once per vector step which envs get a hint; every env
not chosen shows the neutral hint, exactly as between two hints of the fixed cadence.

- Cadence. ``episode`` (the thesis's, the default): an env is due at every k-th step of its
  own episode, so the envs fall out of step after their first episodes and, with 8 envs at
  k=5, some env is due at about 83% of the vector steps (1 − (4/5)^8). ``aligned``: every
  env is due at the same vector steps (every k-th), so k=5 makes one call every 5 vector
  steps; an env's first step of an episode is then not always hinted.
- Schedule. ``fixed``: k is ``every``. ``progress``: k grows linearly from ``every`` to
  ``every_max`` as the rolling success rate (the last ``window`` episodes) goes from 0 to 1,
  so a policy that succeeds asks less. ``uncertainty``: at each step the cadence makes due,
  ask only for the envs where the policy's action entropy, on the observation with the
  neutral hint, is above ``threshold`` (as a share of the largest entropy, log |A|): one
  extra forward pass, far cheaper than a model call. On a domain with action masks the
  entropy is the masked distribution's and its largest value log of the number of legal
  actions (a state with one legal move is certain): DoND has 129 actions and a state allows
  at most 40, so the unmasked entropy over log 129 misjudges every state. A PPO policy's
  entropy stays near log |A| for a long time, so a fixed threshold skips little early on;
  with ``budget`` B
  the threshold is instead the (1 − B) quantile of the last ``budget_window`` entropies of
  due envs, so about a share B of the due hints is asked, the most uncertain ones, however
  far the policy's entropy has fallen. Until the policy exists (the first reset), every
  due env is asked.
- Probability. A due hint is given only with probability ``probability`` (the thesis used
  0.5 for its LLM runs and 1 for the oracle).
"""

from __future__ import annotations

import inspect
import math
from collections import Counter, deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

Cadence = Literal["episode", "aligned"]
ScheduleKind = Literal["fixed", "progress", "uncertainty"]
PolicyEntropy = Callable[[Mapping[str, np.ndarray], np.ndarray | None], np.ndarray]
"""(a batched observation with the neutral hint, the legal actions' masks or None) → the
policy's action entropy per env, over the legal actions when masks are given."""
ActionMasks = Callable[[], np.ndarray | None]
"""The envs' legal actions now (n_envs × |A|), or None on a domain without masks."""


@dataclass(frozen=True)
class ScheduleConfig:
    kind: ScheduleKind = "fixed"
    cadence: Cadence = "episode"
    every: int = 1
    """k, and progress's shortest cadence."""
    every_max: int = 20
    """progress: k at a rolling success rate of 1."""
    window: int = 100
    """progress: episodes in the rolling success rate."""
    threshold: float = 0.5
    """uncertainty: ask when entropy / log |A| is above this (unless ``budget`` is set)."""
    budget: float | None = None
    """uncertainty: ask for about this share of the due hints, the most uncertain ones (the
    threshold is then the running (1 − budget) quantile of recent entropies)."""
    budget_window: int = 2048
    """uncertainty with a budget: how many recent entropies of due envs set the quantile."""
    probability: float = 1.0
    """A due hint is given with this probability (below 1: hint dropout, so that the policy
    meets both the hinted and the hint-free view all along)."""
    withdraw: tuple[float, float] | None = None
    """Withdrawal: the chance that a due hint is given (times ``probability``) falls
    linearly from 1 at this share A of the budget to 0 at share B; after B none is."""

    def __post_init__(self) -> None:
        if self.every < 1 or self.every_max < self.every:
            raise ValueError(
                f"need 1 <= every <= every_max, got every={self.every}, every_max={self.every_max}"
            )
        if not 0 <= self.probability <= 1:
            raise ValueError(f"the hint probability must be in [0, 1], got {self.probability}")
        if not 0 <= self.threshold <= 1:
            raise ValueError(f"the entropy threshold must be in [0, 1], got {self.threshold}")
        if self.window < 1:
            raise ValueError(f"the success window must be at least 1, got {self.window}")
        if self.budget is not None and not 0 < self.budget <= 1:
            raise ValueError(f"the uncertainty budget must be in (0, 1], got {self.budget}")
        if self.budget_window < 1:
            raise ValueError(f"the budget window must be at least 1, got {self.budget_window}")
        if self.withdraw is not None:
            start, end = self.withdraw
            if not 0 <= start <= end <= 1:
                raise ValueError(f"need 0 <= A <= B <= 1 for the withdrawal A:B, got {start}:{end}")

    def given(self, progress: float) -> float:
        """The chance that a due hint is given at ``progress`` (the share of the budget done).

        >>> c = ScheduleConfig(probability=0.8, withdraw=(0.25, 0.75))
        >>> [round(c.given(p), 2) for p in (0.0, 0.25, 0.5, 0.75, 1.0)]
        [0.8, 0.8, 0.4, 0.0, 0.0]
        """
        if self.withdraw is None:
            return self.probability
        start, end = self.withdraw
        if progress <= start:
            share = 1.0
        elif progress >= end:
            share = 0.0
        else:
            share = 1.0 - (progress - start) / (end - start)
        return self.probability * share


def parse_withdraw(text: str | None) -> tuple[float, float] | None:
    """``--hint-withdraw A:B`` as a pair.

    >>> parse_withdraw("0.25:0.75")
    (0.25, 0.75)
    """
    if text is None:
        return None
    parts = str(text).split(":")
    try:
        start, end = (float(p) for p in parts)
    except ValueError:
        raise ValueError(
            f"--hint-withdraw takes A:B, two shares of the budget, not {text!r}"
        ) from None
    return start, end


class HintSchedule:
    """Decides, per vector step, which envs are asked for a hint, and counts its decisions."""

    def __init__(self, config: ScheduleConfig, n_actions: int, seed: int = 0) -> None:
        self.config = config
        self.max_entropy = math.log(n_actions) if n_actions > 1 else 1.0
        self._rng = np.random.default_rng(seed)
        self._successes: deque[bool] = deque(maxlen=config.window)
        self._entropies: deque[float] = deque(maxlen=config.budget_window)
        self._vector_step = 0
        self.policy_entropy: PolicyEntropy | None = None
        """Set by the trainer once the policy exists (``uncertainty`` only)."""
        self.threshold_now: float | None = config.threshold if config.budget is None else None
        """uncertainty: the threshold last applied (with a budget it moves)."""
        self.asked = 0
        """Hints asked for (env steps)."""
        self.calls = 0
        """Vector steps with at least one hint asked for (one batched call each)."""
        self.skipped: Counter[str] = Counter()
        """Due hints not asked for, by why: ``certain`` (the policy was sure),
        ``probability`` or ``withdrawn`` (the withdrawal's share of them)."""
        self.progress = 0.0
        """The share of the run's budget done, set by the trainer (``HintProgress``): the
        withdrawal reads it."""

    @property
    def needs_policy(self) -> bool:
        return self.config.kind == "uncertainty"

    def set_policy(self, entropy: PolicyEntropy) -> None:
        self.policy_entropy = entropy

    @property
    def every(self) -> int:
        """The cadence k now."""
        c = self.config
        if c.kind != "progress" or not self._successes:
            return c.every
        rate = sum(self._successes) / len(self._successes)
        return round(c.every + (c.every_max - c.every) * rate)

    def success_rate(self) -> float | None:
        return sum(self._successes) / len(self._successes) if self._successes else None

    def reset(self) -> None:
        """All envs were reset: the aligned cadence starts again (the success rate stays)."""
        self._vector_step = 0

    def episode_ended(self, success: bool) -> None:
        self._successes.append(success)

    def due(
        self,
        episode_steps: np.ndarray,
        neutral_obs: Callable[[], Mapping[str, np.ndarray]],
        action_masks: ActionMasks | None = None,
    ) -> list[int]:
        """The envs asked for a hint at this vector step (call once per step).

        ``episode_steps`` is each env's step within its episode; ``neutral_obs`` builds the
        observation with the neutral hint and ``action_masks`` the legal actions, both
        called only when the policy must judge.
        """
        k = self.every
        if self.config.cadence == "aligned":
            mask = np.full(len(episode_steps), self._vector_step % k == 0)
        else:
            mask = episode_steps % k == 0
        self._vector_step += 1
        if mask.any() and self.needs_policy and self.policy_entropy is not None:
            masks = action_masks() if action_masks is not None else None
            entropy = self._normalised(self.policy_entropy(neutral_obs(), masks), masks)
            if self.config.budget is not None:
                # Equal entropies (the same first observation of every episode, say) would
                # all fall on the quantile and none be asked: a jitter far below any real
                # difference breaks the ties at random.
                entropy = entropy + self._rng.uniform(0, 1e-9, len(entropy))
            uncertain = entropy > self._record_and_threshold(entropy[mask])
            self.skipped["certain"] += int((mask & ~uncertain).sum())
            mask &= uncertain
        chance = self.config.given(self.progress)
        if mask.any() and chance < 1:
            given = self._rng.random(len(mask)) < chance
            reason = "probability" if chance == self.config.probability else "withdrawn"
            self.skipped[reason] += int((mask & ~given).sum())
            mask &= given
        due = [int(i) for i in np.flatnonzero(mask)]
        self.asked += len(due)
        self.calls += bool(due)
        return due

    def _normalised(self, entropy: np.ndarray, masks: np.ndarray | None) -> np.ndarray:
        """Each entropy as a share of the largest possible: log |A|, or with masks log of
        the number of legal actions (0 where one or none is legal: nothing to judge)."""
        values = np.asarray(entropy, dtype=np.float64)
        if masks is None:
            return values / self.max_entropy
        legal = np.asarray(masks, dtype=bool).sum(axis=-1)
        largest = np.log(np.maximum(legal, 2))
        return np.where(legal > 1, values / largest, 0.0)

    def _record_and_threshold(self, due_entropies: np.ndarray) -> float:
        """The fixed threshold, or with a budget the running quantile that asks about that
        share of the due envs (the due envs' entropies are recorded first)."""
        budget = self.config.budget
        if budget is None:
            return self.config.threshold
        self._entropies.extend(due_entropies.tolist())
        if budget >= 1:
            return -math.inf
        self.threshold_now = float(np.quantile(np.fromiter(self._entropies, float), 1 - budget))
        return self.threshold_now

    def state_dict(self) -> dict[str, Any]:
        """Its counters and what it has seen (the success and entropy windows, its RNG), for
        a checkpoint; the aligned cadence restarts with the envs."""
        return {
            "rng": self._rng.bit_generator.state,
            "successes": list(self._successes),
            "entropies": list(self._entropies),
            "threshold_now": self.threshold_now,
            "asked": self.asked,
            "calls": self.calls,
            "skipped": dict(self.skipped),
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self._rng.bit_generator.state = dict(state["rng"])
        self._successes.clear()
        self._successes.extend(state["successes"])
        self._entropies.clear()
        self._entropies.extend(state["entropies"])
        self.threshold_now = state["threshold_now"]
        self.asked, self.calls = int(state["asked"]), int(state["calls"])
        self.skipped = Counter(state["skipped"])

    def summary(self) -> dict[str, Any]:
        """What the run's summary.json records of the schedule."""
        c = self.config
        return {
            "kind": c.kind,
            "cadence": c.cadence,
            "every": c.every,
            "every_max": c.every_max if c.kind == "progress" else None,
            "threshold": c.threshold if c.kind == "uncertainty" and c.budget is None else None,
            "budget": c.budget if c.kind == "uncertainty" else None,
            "budget_window": c.budget_window if c.budget is not None else None,
            "threshold_at_end": self.threshold_now if c.kind == "uncertainty" else None,
            "probability": c.probability,
            "withdraw": list(c.withdraw) if c.withdraw is not None else None,
            "asked": self.asked,
            "calls": self.calls,
            "skipped": dict(sorted(self.skipped.items())),
            "every_at_end": self.every,
        }


def sb3_policy_entropy(model: Any) -> PolicyEntropy:
    """The action entropy of an SB3 actor-critic policy (PPO, A2C, MaskablePPO) on a batched
    observation; MaskablePPO's over the legal actions when masks are given."""
    import torch

    policy = getattr(model, "policy", None)
    if policy is None or not hasattr(policy, "get_distribution"):
        raise ValueError(
            f"--schedule uncertainty needs a policy with an action distribution (ppo, a2c); "
            f"{type(model).__name__} has none"
        )
    maskable = "action_masks" in inspect.signature(policy.get_distribution).parameters

    def entropy(obs: Mapping[str, np.ndarray], masks: np.ndarray | None) -> np.ndarray:
        if masks is not None and not maskable:
            raise ValueError(
                f"{type(model).__name__}'s policy cannot mask actions, and this domain needs it"
            )
        with torch.no_grad():
            tensor, _ = policy.obs_to_tensor(dict(obs))
            kwargs = {"action_masks": masks} if masks is not None else {}
            values: np.ndarray = policy.get_distribution(tensor, **kwargs).entropy().cpu().numpy()
        return values

    return entropy
