"""The hint contract, o'_t = {o_t, h_t, h_avail} for a batch of envs (thesis 4.4), apart from
any vector-env API.

``HintCore`` holds what a hinted run keeps per env and per run, and the adapters only move
data between it and their library's vector env: ``HintObservation`` (an SB3
``VecEnvWrapper``, ``rl_trainer.core.wrappers``) and ``HintVectorObservation`` (a
Gymnasium ``VectorWrapper``, ``rl_trainer.core.gym_vector``).

- Which envs are asked: at every k-th step of an episode (``hint_every``) an env is due,
  unless a ``HintSchedule`` (``rl_trainer.core.schedule``) decides otherwise; one batched call
  asks the hint source for all the envs that are due.
- What the observation shows: the hint in ``hint`` (the domain's encoder's form) and
  ``hint_available`` (1.0 or 0.0). In between two hints an env shows the neutral hint (all
  zeros, ``hint_available=0``), as in the thesis; ``hold`` mode repeats the last hint
  instead. On a domain whose action indices name other things in other states (the text
  domain's command slots), a held hint follows its action's name to its new index, and
  ends when the action is gone. Any failure of the source, and any action it names that is
  not one, is the neutral hint.
- An observation that ends an episode shows the hint of the step that led to it: no hint
  is asked for it (the oracle has no answer there either), and PPO bootstraps a truncated
  episode's value from it.
- Each step says whether the action was taken under a hint and whether it followed it; an
  episode's last step carries the episode's shares.
- The run's counts: hints not shown, by reason (``unavailable``), and the shown hints
  against the oracle (``quality``), kept by a checkpoint with the schedule's state.
"""

from __future__ import annotations

import logging
from collections import Counter, deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, TypedDict, Unpack, get_args

import numpy as np
from gymnasium import spaces

from hintrl_schemas import Hint, UnavailableReason
from rl_trainer.core.hint_quality import HintQuality
from rl_trainer.core.hint_sources import HintProvider, HintQuery
from rl_trainer.core.schedule import HintSchedule, ScheduleConfig
from rl_trainer.domains import DEFAULT_DOMAIN, TrainerDomain, get_domain
from rl_trainer.domains.base import HintEncoder, encode_hints, is_success

log = logging.getLogger(__name__)

HintMode = Literal["neutral", "hold"]
Observations = Mapping[str, np.ndarray]
"""A batch of Dict observations: one array per key, one row per env."""


@dataclass(frozen=True)
class _Held:
    """``hold`` mode: the last hint given to an env, and its action's name in the state it
    was given for (None on a domain whose actions are the same in every state)."""

    action: int
    confidence: float | None
    name: str | None


class HintOptions(TypedDict, total=False):
    """How a wrapper hints (every adapter's keyword arguments; each is optional)."""

    hint_every: int
    """k: an env is due at every k-th step of its episode (1, every step, by default);
    ignored when ``schedule`` is given."""
    history: int
    """How many of its last actions a request carries (0 by default)."""
    encoding: str
    """The domain's hint encoding: ``onehot`` (the default) or ``index``, or one the domain
    adds."""
    mode: HintMode
    """Between two hints: ``neutral`` (the default) shows none, ``hold`` the last."""
    domain: TrainerDomain | None
    """The envs' domain (None, the default: ``DEFAULT_DOMAIN``)."""
    schedule: HintSchedule | None
    """Which envs are asked at each step (None, the default: every ``hint_every``-th step)."""


class HintCore:
    """The hints of ``n_envs`` envs from ``provider`` (the module docstring; ``HintOptions``
    says what ``options`` may set).

    An adapter calls ``restart`` when every env was reset, ``record`` for each env after a
    step (with the action taken), ``terminal`` for an observation that ended an episode,
    and ``observe`` once per step with the batch the agent acts on next.
    """

    def __init__(self, n_envs: int, provider: HintProvider, **options: Unpack[HintOptions]) -> None:
        unknown = sorted(set(options) - set(HintOptions.__optional_keys__))
        if unknown:
            raise TypeError(f"unknown hint options: {', '.join(unknown)}")
        hint_every = options.get("hint_every", 1)
        mode = options.get("mode", "neutral")
        if hint_every < 1:
            raise ValueError(f"hint_every must be at least 1, got {hint_every}")
        if mode not in get_args(HintMode):
            raise ValueError(f"the hint mode must be one of {get_args(HintMode)}, got {mode!r}")
        self.n_envs = n_envs
        self.provider = provider
        self.hint_every = hint_every
        self.mode = mode
        self.domain = options.get("domain") or get_domain(DEFAULT_DOMAIN)
        self.actions = self.domain.actions
        self.n_actions = len(self.actions)
        self.encoder = self.domain.hint_encoder(options.get("encoding", "onehot"))
        self.schedule = options.get("schedule") or HintSchedule(
            ScheduleConfig(every=hint_every), self.n_actions
        )
        self._steps = np.zeros(n_envs, dtype=np.int64)
        history = options.get("history", 0)
        self._history: list[deque[str]] = [deque(maxlen=history) for _ in range(n_envs)]
        # The hint in the observation each env's agent acts on now, and its confidence.
        self._shown: list[int | None] = [None] * n_envs
        self._confidence: list[float | None] = [None] * n_envs
        self._held: list[_Held | None] = [None] * n_envs
        self._episode = np.zeros((n_envs, 3), dtype=np.int64)  # steps, under a hint, followed
        self.unavailable: Counter[str] = Counter()
        """Hints asked for and not shown, by reason (timeouts, a failed oracle, …)."""
        self.quality = HintQuality()
        """Shown hints against the oracle, where the envs compute it (never shown)."""

    def space(self, inner: spaces.Space[Any]) -> spaces.Dict:
        """One env's observation space with the hint keys (``inner`` must be a Dict)."""
        if not isinstance(inner, spaces.Dict):
            raise TypeError(f"hints need a Dict observation space, got {inner}")
        return hinted_space(inner, self.encoder)

    # A run's counts --------------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """The run's counts, for a checkpoint: hints not shown, the hint quality's pairs and
        the schedule's state (the per-env episode state restarts with the envs)."""
        return {
            "unavailable": dict(self.unavailable),
            "quality": dict(self.quality.pairs),
            "schedule": self.schedule.state_dict(),
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.unavailable = Counter(state["unavailable"])
        self.quality.pairs = Counter(state["quality"])
        self.schedule.load_state_dict(state["schedule"])

    # The envs' episodes ----------------------------------------------------------------------

    def restart(self) -> None:
        """Every env was reset: each starts a new episode (the run's counts stay)."""
        self._steps[:] = 0
        self.schedule.reset()
        for h in self._history:
            h.clear()
        self._held = [None] * self.n_envs
        self._episode[:] = 0

    def record(
        self, i: int, action: int, info: Mapping[str, Any], done: bool
    ) -> dict[str, dict[str, Any]]:
        """Env ``i`` took ``action`` and its step's info is ``info``: what its info gains,
        ``hint`` (whether the action was taken under a hint, and followed it) and, where the
        step ended the episode (``done``), ``hint_episode`` (the episode's shares)."""
        shown = self._shown[i]
        followed = shown is not None and action == shown
        out: dict[str, dict[str, Any]] = {
            "hint": {"available": shown is not None, "followed": followed}
        }
        self._episode[i] += (1, shown is not None, followed)
        # A domain whose action names are slots (text) says what was played.
        self._history[i].append(str(info.get("action_text") or self.actions[action]))
        if not done:
            self._steps[i] += 1
            return out
        self.schedule.episode_ended(is_success(info))
        steps, hinted, n_followed = self._episode[i]
        out["hint_episode"] = {
            "available": hinted / max(steps, 1),
            "followed": n_followed / hinted if hinted else None,
        }
        self._steps[i] = 0
        self._history[i].clear()
        self._held[i] = None
        self._episode[i] = 0
        return out

    def history(self, i: int) -> tuple[str, ...]:
        """The last actions env ``i`` played in this episode, oldest first, as a request's
        ``history`` names them."""
        return tuple(self._history[i])

    def terminal(self, observation: Mapping[str, Any], i: int) -> dict[str, Any]:
        """One env's observation that ended its episode, with the hint of the step that led
        to it (see the module docstring): with the neutral hint instead, at f=1 a truncated
        episode's value would be read from an input the network never sees anywhere else."""
        shown = self._shown[i]
        out = dict(observation)
        out["hint"] = encode_hints(self.encoder, [shown], [self._confidence[i]])[0]
        out["hint_available"] = np.array([0.0 if shown is None else 1.0], dtype=np.float32)
        return out

    # Hints -----------------------------------------------------------------------------------

    def observe(
        self,
        obs: Observations,
        contexts: Sequence[Mapping[str, Any]],
        *,
        ended: Sequence[bool] | np.ndarray | None = None,
    ) -> dict[str, np.ndarray]:
        """The batch ``obs`` with the hint keys, asking the source for the envs that are due.

        ``contexts`` is each env's info for the state in ``obs`` (its reset info after a
        reset). ``ended`` marks the rows that end an episode (a vector env that resets at
        the next step returns those): they are not asked and show the last step's hint.
        """
        live = None if ended is None or not np.any(ended) else np.flatnonzero(~np.asarray(ended))
        due = self._due(obs, contexts, live)
        hints = self._ask(obs, due, contexts) if due else []
        hold = self.mode == "hold"
        # The rows that end an episode keep the hint of the step that led to them.
        shown: list[int | None] = list(self._shown) if live is not None else [None] * self.n_envs
        confidence: list[float | None] = (
            list(self._confidence) if live is not None else [None] * self.n_envs
        )
        for i in range(self.n_envs) if live is None else live.tolist():
            shown[i], confidence[i] = self._held_now(obs, i) if hold else (None, None)
        for i, hint in zip(due, hints, strict=True):
            shown[i] = hint.action if hint.available else None
            confidence[i] = hint.confidence if hint.available else None
            if not hint.available:
                self.unavailable[str(hint.reason or "unknown")] += 1
            elif hint.action is not None:
                oracle = contexts[i].get("oracle_action")
                if oracle is not None:
                    self.quality.add(hint.action, int(oracle))
            self._held[i] = self._hold(obs, i, shown[i], confidence[i])
        self._shown, self._confidence = shown, confidence
        out = dict(obs)
        out["hint"] = encode_hints(self.encoder, shown, confidence)
        out["hint_available"] = np.array(
            [[1.0 if s is not None else 0.0] for s in shown], dtype=np.float32
        )
        return out

    def _due(
        self, obs: Observations, contexts: Sequence[Mapping[str, Any]], live: np.ndarray | None
    ) -> list[int]:
        """The envs asked at this step: the schedule's choice among the ``live`` rows (all
        rows when None)."""
        if live is None:
            return self.schedule.due(
                self._steps, lambda: self._neutral(obs), lambda: self._action_masks(contexts)
            )
        rows = {key: np.asarray(value)[live] for key, value in obs.items()}
        chosen = self.schedule.due(
            self._steps[live],
            lambda: with_neutral_hints(rows, self.encoder, len(live)),
            lambda: self._action_masks([contexts[i] for i in live.tolist()]),
        )
        return [int(live[k]) for k in chosen]

    def _ask(
        self, obs: Observations, due: list[int], contexts: Sequence[Mapping[str, Any]]
    ) -> list[Hint]:
        domain = self.domain
        queries = [
            HintQuery(
                env_index=i,
                domain=domain.name,
                state=domain.state_of(obs, i),
                goal=domain.goal_of(contexts[i]),
                history=self.history(i),
                oracle_action=contexts[i].get("oracle_action"),
                action_mask=domain.action_mask(contexts[i]),
            )
            for i in due
        ]
        try:
            hints = self.provider.hints(queries)
        except Exception:
            # A source must never stop training: its failure is the neutral hint.
            log.exception("the hint source failed")
            return [Hint.neutral(UnavailableReason.backend_error)] * len(queries)
        for k, hint in enumerate(hints):
            if hint.available and not (
                hint.action is not None and 0 <= hint.action < self.n_actions
            ):
                hints[k] = Hint.neutral(UnavailableReason.invalid_output)
        return hints

    def _hold(
        self, obs: Observations, i: int, action: int | None, confidence: float | None
    ) -> _Held | None:
        """What ``hold`` mode keeps of the hint just given to env ``i``."""
        if action is None:
            return None
        names_of = self.domain.action_names_of
        if names_of is None:
            return _Held(action, confidence, None)
        names = names_of(obs, i)
        # A slot past the state's actions names nothing: nothing to follow to a new index.
        return _Held(action, confidence, names[action]) if action < len(names) else None

    def _held_now(self, obs: Observations, i: int) -> tuple[int | None, float | None]:
        """``hold`` mode: the held hint's action in env ``i``'s state now, found by its name
        where the domain's actions change from state to state; the hold ends when the
        action is gone."""
        held = self._held[i]
        if held is None:
            return None, None
        if held.name is None:
            return held.action, held.confidence
        assert self.domain.action_names_of is not None
        names = list(self.domain.action_names_of(obs, i))
        if held.name not in names:
            self._held[i] = None
            return None, None
        return names.index(held.name), held.confidence

    def _action_masks(self, contexts: Sequence[Mapping[str, Any]]) -> np.ndarray | None:
        if not self.domain.has_action_masks:
            return None
        rows = []
        for context in contexts:
            mask = self.domain.action_mask(context)
            assert mask is not None, "a domain with action masks has one in every info"
            rows.append(mask)
        return np.stack(rows)

    def _neutral(self, obs: Observations) -> dict[str, np.ndarray]:
        return with_neutral_hints(obs, self.encoder, self.n_envs)


def hinted_space(inner: spaces.Dict, encoder: HintEncoder) -> spaces.Dict:
    """``inner`` with the ``hint`` and ``hint_available`` keys a hinted policy reads."""
    hint_available = spaces.Box(0.0, 1.0, (1,), dtype=np.float32)
    return spaces.Dict({**inner.spaces, "hint": encoder.space, "hint_available": hint_available})


def with_neutral_hints(obs: Observations, encoder: HintEncoder, n: int) -> dict[str, np.ndarray]:
    """A batch of ``n`` observations with the neutral hint shown in each."""
    out = dict(obs)
    out["hint"] = encoder.encode([None] * n)
    out["hint_available"] = np.zeros((n, 1), dtype=np.float32)
    return out


class HintedVectors:
    """What a hint wrapper shows of its ``core``, whichever vector API it adapts: its
    schedule, its counts, and the counts' checkpoint (``HintCore.state_dict``)."""

    core: HintCore

    @property
    def provider(self) -> HintProvider:
        return self.core.provider

    @property
    def schedule(self) -> HintSchedule:
        return self.core.schedule

    @property
    def domain(self) -> TrainerDomain:
        return self.core.domain

    @property
    def unavailable(self) -> Counter[str]:
        """Hints asked for and not shown, by reason (timeouts, a failed oracle, …)."""
        return self.core.unavailable

    @property
    def quality(self) -> HintQuality:
        """Shown hints against the oracle, where the envs compute it (never shown)."""
        return self.core.quality

    def state_dict(self) -> dict[str, Any]:
        return self.core.state_dict()

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.core.load_state_dict(state)
