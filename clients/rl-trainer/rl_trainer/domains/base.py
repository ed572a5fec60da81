"""What a domain gives the trainer: its envs, its oracle, its wire state and its features.

The trainer's core (hint sources, wrapper, algorithms, run log) reads only this interface.
A domain's env keeps a few promises about its ``info`` dicts, so that they also hold in a
``SubprocVecEnv``'s workers:

- ``info["is_success"]`` (bool) on the step that ends an episode;
- ``info["oracle_action"]`` (an action index, or None when the oracle has no answer) on
  every reset and non-final step, when the env was made with ``oracle=True`` (with an
  ``oracle_sample`` below 1, in that share of the episodes only: the others have no key);
- ``info["action_mask"]`` (bool array over ``actions``) and an ``action_masks()`` method on
  the env, when ``has_action_masks``;
- optionally ``info["action_text"]`` on every step: how the action just played is written in
  a request's ``history`` (the text domain's command; without it, the action's name).
"""

from __future__ import annotations

import pkgutil
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any, Protocol, cast, runtime_checkable

import gymnasium as gym
import numpy as np
from gymnasium import spaces

if TYPE_CHECKING:
    from rl_trainer.reporting.thesis import ThesisComparison

StateOf = Callable[[Mapping[str, np.ndarray], int], dict[str, Any]]
"""(a VecEnv's batched observation, env index) → that env's ``state`` for the wire."""
Evaluator = Callable[[Any, Any], str]
"""(an ``httpx.Client`` of the hint server, ``hint-eval``'s ``EvalArgs``) → its tables as
Markdown, with its files written under ``--out``."""


class Oracle(Protocol):
    """The expert's next action for one env; built by the domain, run inside the env."""

    def reset(self) -> int | None:
        """The first action of a new episode; None when the oracle has no answer."""

    def step(self, action_taken: int) -> int | None:
        """The next action after ``action_taken`` (what the agent really did)."""


class HintEncoder(Protocol):
    """How a shown hint (an action index, or None for the neutral hint) enters the
    observation's ``hint`` key; availability is always the separate ``hint_available``."""

    space: spaces.Space[Any]

    def encode(self, shown: Sequence[int | None]) -> np.ndarray:
        """The batch's ``hint`` values, one row per env."""

    def neutral(self) -> np.ndarray:
        """One env's ``hint`` value for no hint (for terminal observations)."""


@runtime_checkable
class ConfidentHintEncoder(Protocol):
    """A hint encoder that also shows each hint's confidence (``Hint.confidence``)."""

    def encode_confident(
        self, shown: Sequence[int | None], confidence: Sequence[float | None]
    ) -> np.ndarray:
        """As ``encode``; ``confidence`` is each shown hint's, None where the source gave
        none."""


def encode_hints(
    encoder: HintEncoder, shown: Sequence[int | None], confidence: Sequence[float | None]
) -> np.ndarray:
    """The batch's ``hint`` values; the confidences reach only an encoder that shows them."""
    if isinstance(encoder, ConfidentHintEncoder):
        return encoder.encode_confident(shown, confidence)
    return encoder.encode(shown)


class OneHotHints:
    """One-hot over the actions, all zeros for none (the thesis's default)."""

    def __init__(self, actions: Sequence[str]) -> None:
        self.n = len(actions)
        self.space: spaces.Space[Any] = spaces.Box(0.0, 1.0, (self.n,), dtype=np.float32)

    def encode(self, shown: Sequence[int | None]) -> np.ndarray:
        onehot = np.zeros((len(shown), self.n), dtype=np.float32)
        for i, s in enumerate(shown):
            if s is not None:
                onehot[i, s] = 1.0
        return onehot

    def neutral(self) -> np.ndarray:
        return np.zeros(self.n, dtype=np.float32)


class IndexHints:
    """The action's index, ``len(actions)`` meaning none (thesis Figure 5.7)."""

    def __init__(self, actions: Sequence[str]) -> None:
        self.n = len(actions)
        self.space: spaces.Space[Any] = spaces.Discrete(self.n + 1)

    def encode(self, shown: Sequence[int | None]) -> np.ndarray:
        return np.array([self.n if s is None else s for s in shown], dtype=np.int64)

    def neutral(self) -> np.ndarray:
        return np.array(self.n, dtype=np.int64)


HintEncoderFactory = Callable[[Sequence[str]], HintEncoder]

DEFAULT_HINT_ENCODERS: Mapping[str, HintEncoderFactory] = {
    "onehot": OneHotHints,
    "index": IndexHints,
}


@dataclass(frozen=True)
class EnvSettings:
    """What a run asks of its envs."""

    env_id: str
    oracle: bool = False
    """Put the oracle's next action into every info (for oracle hints and hint quality)."""
    oracle_sample: float = 1.0
    """With ``oracle``: the share of episodes that carry it, drawn at each reset (hint
    quality needs only a sample; oracle hints need every step)."""
    options: Any = None
    """An instance of the domain's ``env_options``."""


@dataclass(frozen=True)
class NoOptions:
    """For a domain whose envs take no options."""


class OracleInfo(gym.Wrapper[Any, Any, Any, Any], gym.utils.RecordConstructorArgs):
    """Puts the oracle's next action into ``info["oracle_action"]``, inside the env itself
    (so in a SubprocVecEnv's workers too, where the oracle can see the full state).

    With ``sample`` below 1, each episode carries it with that probability, drawn at its
    reset: an oracle that plans from what it saw earlier in the episode (BabyAI's bot) must
    follow a whole episode, so the sample is of episodes, and the others cost nothing. The
    draws come from a generator of their own, seeded by the reset's seed, so that the env's
    own levels do not change.
    """

    def __init__(
        self,
        env: gym.Env[Any, Any],
        oracle: Callable[[gym.Env[Any, Any]], Oracle],
        sample: float = 1.0,
    ):
        if not 0 <= sample <= 1:
            raise ValueError(f"the oracle's sample must be in [0, 1], got {sample}")
        # Recorded so that ``env.spec.make()`` rebuilds the wrapped env (as for every wrapper
        # of ours).
        gym.utils.RecordConstructorArgs.__init__(self, oracle=oracle, sample=sample)
        super().__init__(env)
        self._oracle = oracle(env)
        self._sample = sample
        self._draws = np.random.default_rng(0)
        self._on = True

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        if kwargs.get("seed") is not None:
            self._draws = np.random.default_rng([int(kwargs["seed"]), 0x0AC1E])
        self._on = self._sample >= 1 or bool(self._draws.random() < self._sample)
        if self._on:
            info["oracle_action"] = self._oracle.reset()
        return obs, info

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        if self._on and not (terminated or truncated):
            info["oracle_action"] = self._oracle.step(int(action))
        return obs, reward, terminated, truncated, info


@dataclass(frozen=True)
class TrainerDomain:
    """One domain on the trainer's side, registered as an entry point (``rl_trainer.domains``).

    >>> from rl_trainer.domains import get_domain
    >>> get_domain("minigrid").actions[:3]
    ('left', 'right', 'forward')
    """

    name: str
    """The wire name (``HintRequest.domain``)."""
    actions: tuple[str, ...]
    """Action names in index order (the env's ``Discrete`` actions)."""
    default_env: str
    """The env id used when the user names only the domain."""
    owns_env: Callable[[str], bool]
    """Whether an env id belongs to this domain (to find the domain from ``--env``)."""
    env_factory: Callable[[EnvSettings], gym.Env[Any, Any]]
    """The env for a run's settings, keeping the ``info`` promises above (``OracleInfo``
    puts an ``Oracle`` into the infos)."""
    state_of: StateOf
    goal_of: Callable[[Mapping[str, Any]], str]
    """An env's goal text from its reset or step info ("" for none)."""
    features_extractor: Callable[[], type[Any]]
    """Returns the SB3 ``BaseFeaturesExtractor`` subclass for this domain's observations
    (with the hint keys); a function, so that torch is imported only when a model is built."""
    takes_env: Callable[[str], bool] | None = None
    """Whether the domain plays an env id that a run names with the domain (``--domain``);
    None: the ids it owns. A generic domain plays more than it claims from ``--env`` alone
    (the text domain any env registered with Gymnasium)."""
    env_options: type[Any] = NoOptions
    """A dataclass of the env's options, declared here only: ``TrainArgs`` gets a field of
    the same name for each (``rl_trainer.config``), so each option is set in one place, on
    the command line or in a sweep's YAML. An option named ``opponent`` makes the domain a
    two-player game: runs group by their opponent, and ``self`` means self-play."""
    has_action_masks: bool = False
    action_names_of: Callable[[Mapping[str, np.ndarray], int], Sequence[str]] | None = None
    """(a batched observation, env index) → what that env's actions name in its state now,
    for a domain whose action indices name other things in other states (the text domain's
    command slots); None where ``actions`` name the same in every state. A held hint
    (``--hint-mode hold``) follows its action by this name."""
    wire_only_keys: tuple[str, ...] = ()
    """Observation keys that carry the state for the hint request only (exact integers, not
    scaled for a network): no policy reads them, whatever the algorithm."""
    hint_encoders: Mapping[str, HintEncoderFactory] = field(
        default_factory=lambda: dict(DEFAULT_HINT_ENCODERS)
    )
    """``--hint-encoding`` name → encoder; a domain may add a structured one."""
    hint_inputs: tuple[str, ...] = ("flat",)
    """``--hint-input`` values its features extractor takes (as ``hint_input``); ``flat``,
    the hint keys as they are, is every domain's."""
    method_label: Callable[[Any], str] = field(default=lambda options: "")
    """What a run's env options add to its method's label in reports (e.g. " +text")."""
    short_env: Callable[[str], str] = field(default=lambda env_id: env_id)
    """An env id as a report's tables and titles write it (e.g. without a family prefix)."""
    graded_return: bool = False
    """Its episodes' return is graded, not only success (reports add a return table)."""
    evaluator: str | None = None
    """``hint-eval``'s evaluation for this domain, an ``Evaluator`` named "module:function";
    by name, so that its code is imported only when it runs (``evaluation()``)."""
    thesis: str | None = None
    """The results page's comparison with the thesis for this domain's envs, a
    ``rl_trainer.reporting.thesis.ThesisComparison`` named "module:attribute" (data,
    imported when a page is written); one domain has it."""
    references: str | None = None
    """Fixed policies' scores on an env, for a results page to read the learnt ones
    against: a function named "module:function", env id → [(policy, mean return, success
    rate)]; imported when a page is written. None: no such yardsticks."""
    results_section: tuple[str, str] | None = None
    """A results page's section of this domain's runs: its title and what the thesis says."""
    eval_options: type[Any] = NoOptions
    """A dataclass of its evaluation's options: ``hint-eval``'s ``EvalArgs`` gets a field
    of the same name for each, as ``TrainArgs`` does for ``env_options``."""

    def takes(self, env_id: str) -> bool:
        """Whether a run that names this domain may name ``env_id`` (``takes_env``)."""
        return (self.owns_env if self.takes_env is None else self.takes_env)(env_id)

    def options_from(self, settings: object, kind: type[Any] | None = None) -> Any:
        """The env options (or ``kind``, another of its options dataclasses, such as
        ``eval_options``), taken from ``settings``' attributes of the same names."""
        kind = self.env_options if kind is None else kind
        names = [f.name for f in fields(kind)]
        return kind(**{name: getattr(settings, name) for name in names if hasattr(settings, name)})

    def evaluation(self) -> Evaluator | None:
        """The ``Evaluator`` that ``evaluator`` names; None for a domain without one."""
        if self.evaluator is None:
            return None
        evaluator: Evaluator = pkgutil.resolve_name(self.evaluator)
        return evaluator

    def reference_scores(self, env_id: str) -> list[tuple[str, float, float]]:
        """What ``references`` gives for ``env_id`` ([] without one)."""
        if self.references is None:
            return []
        scores = cast(
            "Callable[[str], list[tuple[str, float, float]]]",
            pkgutil.resolve_name(self.references),
        )
        return scores(env_id)

    def comparison(self) -> ThesisComparison | None:
        """The ``ThesisComparison`` that ``thesis`` names; None for a domain without one."""
        if self.thesis is None:
            return None
        comparison: ThesisComparison = pkgutil.resolve_name(self.thesis)
        return comparison

    def make_env(
        self,
        env_id: str | None = None,
        *,
        oracle: bool = False,
        options: Any = None,
        oracle_sample: float = 1.0,
    ) -> gym.Env[Any, Any]:
        """An env of this domain; ``oracle`` adds the oracle's action to every info (of
        ``oracle_sample`` of the episodes, where the domain samples)."""
        settings = EnvSettings(
            env_id or self.default_env,
            oracle=oracle,
            oracle_sample=oracle_sample,
            options=self.env_options() if options is None else options,
        )
        return self.env_factory(settings)

    def hint_encoder(self, encoding: str) -> HintEncoder:
        try:
            factory = self.hint_encoders[encoding]
        except KeyError:
            known = ", ".join(self.hint_encoders)
            raise ValueError(
                f"domain {self.name} has no hint encoding {encoding!r} (known: {known})"
            ) from None
        return factory(self.actions)

    def action_mask(self, info: Mapping[str, Any]) -> np.ndarray | None:
        """The legal actions of the state ``info`` belongs to; None when all are legal."""
        if not self.has_action_masks:
            return None
        return np.asarray(info["action_mask"], dtype=bool)


def is_success(info: Mapping[str, Any]) -> bool:
    """Whether the episode that ``info`` ends was a success (every domain's contract)."""
    return bool(info.get("is_success", False))


def wire_request(
    domain: str,
    state: dict[str, Any],
    goal: str,
    *,
    history: Sequence[str] = (),
    options: Mapping[str, str] | None = None,
    deadline_ms: int | None = None,
) -> dict[str, Any]:
    """A ``HintRequest`` as plain JSON; only the options given are sent, so that the
    server's own defaults for the domain apply to the rest."""
    request: dict[str, Any] = {
        "domain": domain,
        "state": state,
        "history": list(history),
        "goal": goal,
    }
    if options:
        request["options"] = dict(options)
    if deadline_ms is not None:
        request["deadline_ms"] = deadline_ms
    return request
