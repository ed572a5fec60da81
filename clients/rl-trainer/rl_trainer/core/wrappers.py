"""The hint wrapper: o'_t = {o_t, h_t, h_avail} for every env of a VecEnv (thesis 4.4).

At every k-th step of an episode (``hint_every``) an env is due; one batched call asks the
hint source for all envs that are due. A ``HintSchedule`` (``rl_trainer.core.schedule``) may
decide instead: an aligned cadence, a cadence that lengthens with success, the policy's
uncertainty, a hint probability. In between, an env shows the neutral hint (all zeros,
``hint_available=0``), as in the thesis; ``hold`` mode repeats the last hint instead. Any
failure of the source is the neutral hint. The terminal observation in ``infos`` gets the
same keys, with the hint shown at the episode's last step (no hint is asked for a state that
ends the episode, and PPO bootstraps a truncated one's value from it).

Each step's info says whether the action was taken under a hint and whether it followed it;
the info of an episode's last step carries the episode's shares in ``hint_episode``.
"""

from __future__ import annotations

import logging
from collections import Counter, deque
from collections.abc import Mapping, Sequence
from typing import Any, Literal

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

from hintrl_schemas import Hint, UnavailableReason
from rl_trainer.core.hint_quality import HintQuality
from rl_trainer.core.hint_sources import HintProvider, HintQuery
from rl_trainer.core.schedule import HintSchedule, ScheduleConfig
from rl_trainer.domains import DEFAULT_DOMAIN, TrainerDomain, get_domain
from rl_trainer.domains.base import HintEncoder, encode_hints, is_success

log = logging.getLogger(__name__)

HintMode = Literal["neutral", "hold"]


class HintObservation(VecEnvWrapper):
    """Adds ``hint`` and ``hint_available`` to a Dict-observation VecEnv of ``domain``.

    ``hint`` is the domain's hint encoder's: by default one-hot over the actions (all zeros
    when none), or with ``encoding="index"`` the action's index, ``len(actions)`` meaning
    none (thesis Figure 5.7). Wrap the DummyVecEnv/SubprocVecEnv itself: the reset infos
    are read from it.
    """

    def __init__(
        self,
        venv: VecEnv,
        provider: HintProvider,
        *,
        hint_every: int = 1,
        history: int = 0,
        encoding: str = "onehot",
        mode: HintMode = "neutral",
        domain: TrainerDomain | None = None,
        schedule: HintSchedule | None = None,
    ) -> None:
        if hint_every < 1:
            raise ValueError(f"hint_every must be at least 1, got {hint_every}")
        inner = venv.observation_space
        if not isinstance(inner, spaces.Dict):
            raise TypeError(f"HintObservation needs a Dict observation space, got {inner}")
        self.domain = domain or get_domain(DEFAULT_DOMAIN)
        self.n_actions = len(self.domain.actions)
        self.encoder = self.domain.hint_encoder(encoding)
        observation_space = hinted_space(inner, self.encoder)
        super().__init__(venv, observation_space=observation_space)
        self.provider = provider
        self.hint_every = hint_every
        self.schedule = schedule or HintSchedule(
            ScheduleConfig(every=hint_every), len(self.domain.actions)
        )
        self.mode = mode
        self.actions = self.domain.actions
        n = venv.num_envs
        self._steps = np.zeros(n, dtype=np.int64)
        self._history: list[deque[str]] = [deque(maxlen=history) for _ in range(n)]
        self._shown: list[int | None] = [None] * n
        self._last: list[int | None] = [None] * n
        self._last_confidence: list[float | None] = [None] * n
        self._episode = np.zeros((n, 3), dtype=np.int64)  # steps, under a hint, followed
        self.unavailable: Counter[str] = Counter()
        """Hints asked for and not shown, by reason (timeouts, a failed oracle, …)."""
        self.quality = HintQuality()
        """Shown hints against the oracle, where the envs compute it (never shown)."""
        self._actions: np.ndarray | None = None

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

    # VecEnv ----------------------------------------------------------------------------------

    def reset(self) -> VecEnvObs:
        obs = self.venv.reset()
        self._steps[:] = 0
        self.schedule.reset()
        for h in self._history:
            h.clear()
        self._last = [None] * self.num_envs
        self._last_confidence = [None] * self.num_envs
        self._episode[:] = 0
        return self._with_hints(obs, self._contexts([False] * self.num_envs, []))

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)
        self.venv.step_async(actions)

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        assert self._actions is not None
        for i, info in enumerate(infos):
            action = int(self._actions[i])
            shown = self._shown[i]
            followed = shown is not None and action == shown
            info["hint"] = {"available": shown is not None, "followed": followed}
            self._episode[i] += (1, shown is not None, followed)
            # A domain whose action names are slots (text) says what was played.
            self._history[i].append(str(info.get("action_text") or self.actions[action]))
            if dones[i]:
                self.schedule.episode_ended(is_success(info))
                steps, hinted, n_followed = self._episode[i]
                info["hint_episode"] = {
                    "available": hinted / max(steps, 1),
                    "followed": n_followed / hinted if hinted else None,
                }
                if "terminal_observation" in info:
                    info["terminal_observation"] = self._terminal_one(
                        info["terminal_observation"], shown, self._last_confidence[i]
                    )
                self._steps[i] = 0
                self._history[i].clear()
                self._last[i] = None
                self._last_confidence[i] = None
                self._episode[i] = 0
            else:
                self._steps[i] += 1
        return self._with_hints(obs, self._contexts(list(dones), infos)), rewards, dones, infos

    # Hints -----------------------------------------------------------------------------------

    def _contexts(
        self, dones: Sequence[bool], infos: Sequence[dict[str, Any]]
    ) -> list[dict[str, Any]]:
        # After an auto-reset the observation is the new episode's first: its info is the
        # reset info, which SB3 keeps on the base VecEnv.
        reset_infos = self.venv.unwrapped.reset_infos
        return [reset_infos[i] if not infos or dones[i] else infos[i] for i in range(self.num_envs)]

    def _with_hints(self, obs: VecEnvObs, contexts: list[dict[str, Any]]) -> dict[str, np.ndarray]:
        assert isinstance(obs, dict)
        due = self.schedule.due(
            self._steps, lambda: self._neutral_batch(obs), lambda: self._action_masks(contexts)
        )
        hints = self._ask(obs, due, contexts) if due else []
        hold = self.mode == "hold"
        shown: list[int | None] = list(self._last) if hold else [None] * self.num_envs
        confidence: list[float | None] = (
            list(self._last_confidence) if hold else [None] * self.num_envs
        )
        for i, hint in zip(due, hints, strict=True):
            shown[i] = hint.action if hint.available else None
            confidence[i] = hint.confidence if hint.available else None
            if not hint.available:
                self.unavailable[str(hint.reason or "unknown")] += 1
            elif hint.action is not None:
                oracle = contexts[i].get("oracle_action")
                if oracle is not None:
                    self.quality.add(hint.action, int(oracle))
            self._last[i] = shown[i]
            self._last_confidence[i] = confidence[i]
        self._shown = shown
        out = dict(obs)
        out["hint"] = encode_hints(self.encoder, shown, confidence)
        out["hint_available"] = np.array(
            [[1.0 if s is not None else 0.0] for s in shown], dtype=np.float32
        )
        return out

    def _ask(
        self, obs: dict[str, np.ndarray], due: list[int], contexts: list[dict[str, Any]]
    ) -> list[Hint]:
        domain = self.domain
        queries = [
            HintQuery(
                env_index=i,
                domain=domain.name,
                state=domain.state_of(obs, i),
                goal=domain.goal_of(contexts[i]),
                history=tuple(self._history[i]),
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

    def _action_masks(self, contexts: list[dict[str, Any]]) -> np.ndarray | None:
        if not self.domain.has_action_masks:
            return None
        rows = []
        for context in contexts:
            mask = self.domain.action_mask(context)
            assert mask is not None, "a domain with action masks has one in every info"
            rows.append(mask)
        return np.stack(rows)

    def _neutral_batch(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return with_neutral_hints(obs, self.encoder, self.num_envs)

    def _terminal_one(
        self, observation: dict[str, Any], shown: int | None, confidence: float | None
    ) -> dict[str, Any]:
        # PPO bootstraps a truncated episode's value from this observation. No hint is asked
        # for a state that ends the episode (the oracle has no answer there either), so it
        # shows the hint of the step that led to it: with the neutral hint instead, at f=1
        # the value would be read from an input the network never sees anywhere else.
        out = dict(observation)
        out["hint"] = encode_hints(self.encoder, [shown], [confidence])[0]
        out["hint_available"] = np.array([0.0 if shown is None else 1.0], dtype=np.float32)
        return out


def hinted_space(inner: spaces.Dict, encoder: HintEncoder) -> spaces.Dict:
    """``inner`` with the ``hint`` and ``hint_available`` keys a hinted policy reads."""
    hint_available = spaces.Box(0.0, 1.0, (1,), dtype=np.float32)
    return spaces.Dict({**inner.spaces, "hint": encoder.space, "hint_available": hint_available})


def with_neutral_hints(
    obs: dict[str, np.ndarray], encoder: HintEncoder, n: int
) -> dict[str, np.ndarray]:
    """A batch of ``n`` observations with the neutral hint shown in each."""
    out = dict(obs)
    out["hint"] = encoder.encode([None] * n)
    out["hint_available"] = np.zeros((n, 1), dtype=np.float32)
    return out
