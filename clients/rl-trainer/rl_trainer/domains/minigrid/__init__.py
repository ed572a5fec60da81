"""Minigrid/BabyAI on the trainer's side: the envs, the BabyAI bot as the oracle, the wire
state of an observation, and the policy's features.

>>> env = make_env("BabyAI-GoToObj-v0", oracle=True)
>>> obs, info = env.reset(seed=0)
>>> sorted(obs), info["mission"], info["oracle_action"]
(['direction', 'image'], 'go to the green key', 2)
>>> hint_request(obs, info["mission"], history=["left"])["state"]["direction"]
2
>>> DOMAIN.owns_env("BabyAI-GoToObj-v0"), DOMAIN.owns_env("tictactoe_v3")
(True, False)
"""

from __future__ import annotations

import contextlib
import io
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING, Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hintrl_schemas.domains.minigrid import ACTIONS
from rl_trainer.domains.base import EnvSettings, OracleInfo, TrainerDomain, wire_request

if TYPE_CHECKING:
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
    from torch import nn
MISSION_TOKENS = 32
"""Mission length in words for the "+Text" observation; longer missions are cut."""

# BabyAI's mission grammar (minigrid.envs.babyai.core.verifier), colours and object types.
_BABYAI_WORDS = (  # noqa: SIM905 - a sentence of words reads better than 33 list items
    "go to the a pick up open put next and then after you your on left right in front of "
    "behind door key ball box goal object red green blue purple yellow grey"
).split()
_WORD_IDS = {word: i + 1 for i, word in enumerate(_BABYAI_WORDS)}


def word_id(word: str) -> int:
    """A word's id in 1..255: fixed for BabyAI's words, a stable hash for any other.

    >>> word_id("go"), word_id("key") == word_id("key")
    (1, True)
    """
    known = _WORD_IDS.get(word)
    if known is not None:
        return known
    free = 255 - len(_WORD_IDS)
    return len(_WORD_IDS) + 1 + zlib.crc32(word.encode()) % free


class QuietReset(gym.Wrapper[Any, Any, Any, Any], gym.utils.RecordConstructorArgs):
    """Keeps BabyAI's level generator quiet: it prints "Sampling rejected…" on reset."""

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        super().__init__(env)

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        with contextlib.redirect_stdout(io.StringIO()):
            return self.env.reset(**kwargs)


class MissionObservation(gym.ObservationWrapper[Any, Any, Any], gym.utils.RecordConstructorArgs):
    """Image and direction, plus the mission as word ids when asked (the thesis's "+Text").

    The ids are the same in every env and process: BabyAI's words (a small grammar) have
    fixed ids, any other word a stable hash into the ids left.
    """

    def __init__(self, env: gym.Env[Any, Any], *, mission: bool) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, mission=mission)
        super().__init__(env)
        inner = env.observation_space
        assert isinstance(inner, spaces.Dict)
        fields: dict[str, spaces.Space[Any]] = {
            "image": inner["image"],
            "direction": spaces.Discrete(4),
        }
        if mission:
            fields["mission"] = spaces.Box(0, 255, (MISSION_TOKENS,), dtype=np.int64)
        self.observation_space = spaces.Dict(fields)
        self._mission = mission

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        out = {"image": observation["image"], "direction": observation["direction"]}
        if self._mission:
            ids = np.zeros(MISSION_TOKENS, dtype=np.int64)
            words = str(observation["mission"]).lower().replace(",", "").split()
            for i, word in enumerate(words[:MISSION_TOKENS]):
                ids[i] = word_id(word)
            out["mission"] = ids
        return out


class FullGrid(gym.ObservationWrapper[Any, Any, Any], gym.utils.RecordConstructorArgs):
    """Minigrid's ``FullyObsWrapper`` (the whole grid), as a wrapper that ``env.spec.make()``
    can rebuild: Minigrid's own does not record its arguments."""

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        from minigrid.wrappers import FullyObsWrapper

        gym.utils.RecordConstructorArgs.__init__(self)
        super().__init__(env)
        self._full = FullyObsWrapper(env)  # type: ignore[no-untyped-call]
        self.observation_space = self._full.observation_space

    def observation(self, observation: Any) -> Any:
        return self._full.observation(observation)  # type: ignore[no-untyped-call]


Observation = Literal["view", "full"]
"""What a Minigrid state shows: the agent's 7×7 view, or the full grid."""
HintView = Literal["agent", "full"]
"""What the hinter reads: what the agent observes, or the full grid whatever it observes."""
HINT_GRID = "hint_grid"
"""The observation key that carries the full grid for the hint request alone
(``--hint-view full`` with the agent's view): no policy reads it."""


class HintGrid(gym.ObservationWrapper[Any, Any, Any], gym.utils.RecordConstructorArgs):
    """Adds ``hint_grid``, the full grid (``FullyObsWrapper``'s image), beside the agent's
    own observation, which stays as it is: the hinter may know more than the agent.

    Its space is int64, not uint8, so that SB3 does not take it for an image (which it would
    transpose and scale): it is the wire's exact integers, as Deal-or-No-Deal's ``wire``.
    """

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        from minigrid.wrappers import FullyObsWrapper

        gym.utils.RecordConstructorArgs.__init__(self)
        super().__init__(env)
        self._full = FullyObsWrapper(env)  # type: ignore[no-untyped-call]
        inner, full = env.observation_space, self._full.observation_space
        assert isinstance(inner, spaces.Dict)
        assert isinstance(full, spaces.Dict)
        shape = full["image"].shape
        self.observation_space = spaces.Dict(
            {**inner.spaces, HINT_GRID: spaces.Box(0, 255, shape, dtype=np.int64)}
        )

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        # FullyObsWrapper reads the grid, the agent's cell and direction from the unwrapped
        # env, so the observation it is given does not matter.
        grid = self._full.observation({})["image"]  # type: ignore[no-untyped-call]
        return {**observation, HINT_GRID: grid.astype(np.int64)}


@dataclass(frozen=True)
class MinigridOptions:
    """The env options a run may set (``TrainArgs`` fields of the same names)."""

    mission_tokens: bool = False
    """The mission as word ids in the observation (the thesis's "+Text")."""
    observation: Observation = "view"
    """view: Minigrid's 7×7 egocentric view; full: the whole grid (``FullyObsWrapper``, raw
    integers, the agent's cell [10, colour, direction]), the thesis's observation."""
    hint_view: HintView = "agent"
    """What the hint requests show the hinter: agent, what the agent observes
    (--observation); full, the whole grid (the thesis's LLM input) while the agent keeps
    its own observation. The state on the wire is then the grid, so the hints, and their
    cache keys, are another run's."""


@dataclass(frozen=True)
class MinigridEvalOptions:
    """hint-eval's options for Minigrid (``EvalArgs`` fields of the same names)."""

    observation: tuple[Observation, ...] = ("view",)
    """The state each prompt shows, the agent's 7×7 view or the full grid (what the
    thesis's LLM saw, and ``rl-trainer --hint-view full``'s); the bot, and so the states
    and its actions, are the same. Give both (``--observation view full``) to compare them
    as one more prompt option, on the same states."""
    student_labels: int = 0
    """Evaluate the student hinter alone instead of the variants: a fresh student learns
    the model's hints on this many bot states of seeds 0, 1, ... (a neutral hint teaches
    nothing), in one prompt variant (each of --encodings, --promptings and --abstractions
    given once, or the shipped default); 0: off. Needs torch."""
    student_heldout: int = 200
    """With --student-labels: bot states of held-out seeds (10000, 10001, ...) on which the
    student, the model, uniform chance and always forward meet the bot."""
    student_label_batch: int = 8
    """With --student-labels: the labels between two training rounds of the student, as the
    server trains a round per batch of model answers (not --batch-size, the requests per
    POST)."""


def method_label(options: MinigridOptions) -> str:
    """Runs with the mission as word ids are the thesis's "+Text" methods; runs whose hinter
    reads the full grid are other methods too (and so have their own run folders)."""
    label = " +text" if options.mission_tokens else ""
    return label + (" full-grid hints" if options.hint_view == "full" else "")


class SuccessInfo(gym.Wrapper[Any, Any, Any, Any], gym.utils.RecordConstructorArgs):
    """Puts the mission into every info and ``is_success`` into the last step's: BabyAI
    rewards only success, with a positive reward when the episode terminates."""

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        super().__init__(env)

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        info["mission"] = mission_of(self.env)
        return obs, info

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        info["mission"] = mission_of(self.env)
        if terminated or truncated:
            info["is_success"] = bool(terminated and float(reward) > 0)
        return obs, reward, terminated, truncated, info


def env_factory(settings: EnvSettings) -> gym.Env[Any, Any]:
    import minigrid  # noqa: F401 - registers the Minigrid and BabyAI ids

    options = settings.options or MinigridOptions()
    env: gym.Env[Any, Any] = SuccessInfo(QuietReset(gym.make(settings.env_id)))
    if options.observation == "full":
        env = FullGrid(env)
    env = MissionObservation(env, mission=options.mission_tokens)
    if options.hint_view == "full" and options.observation != "full":
        # With --observation full the image is the grid already: nothing to add.
        env = HintGrid(env)
    return OracleInfo(env, BotOracle, settings.oracle_sample) if settings.oracle else env


def make_env(
    env_id: str, *, mission_tokens: bool = False, oracle: bool = False
) -> gym.Env[Any, Any]:
    """The env as the trainer sees it; ``oracle`` adds the bot's action to every info."""
    return env_factory(EnvSettings(env_id, oracle=oracle, options=MinigridOptions(mission_tokens)))


def owns_env(env_id: str) -> bool:
    return env_id.startswith(("MiniGrid-", "BabyAI-"))


def mission_of(env: gym.Env[Any, Any]) -> str:
    return str(env.unwrapped.mission)  # type: ignore[attr-defined]


def state_of(obs: Mapping[str, np.ndarray], i: int) -> dict[str, Any]:
    """Env ``i``'s wire state: Minigrid's own ``image`` (indexed [x][y]) and ``direction``;
    the view or, with ``--observation full`` or ``--hint-view full``, the full grid (the
    schema tells them apart)."""
    image = obs[HINT_GRID] if HINT_GRID in obs else obs["image"]
    return {"image": image[i].tolist(), "direction": int(obs["direction"][i])}


def goal_of(info: Mapping[str, Any]) -> str:
    return str(info.get("mission", ""))


def hint_request(
    obs: dict[str, Any],
    mission: str,
    *,
    history: Sequence[str] = (),
    options: dict[str, str] | None = None,
    deadline_ms: int | None = None,
) -> dict[str, Any]:
    """The wire request for one env's observation (``hintrl_schemas`` validates it)."""
    batch = {k: np.asarray(obs[k])[None] for k in ("image", "direction", HINT_GRID) if k in obs}
    return wire_request(
        DOMAIN.name,
        state_of(batch, 0),
        mission,
        history=history,
        options=options,
        deadline_ms=deadline_ms,
    )


class BotOracle:
    """The BabyAI bot for one env: recreated at every reset, replanned every step.

    It is told the action the agent really took, so it replans from where the agent is
    when the agent did not follow it. When it cannot plan even afresh (BabyAI's bot gives
    up on some states the agent led it into), it has no action: None, never a guess. The
    bot is BabyAI's own, reading the view the env already computed
    (``rl_trainer.domains.minigrid.bot``): the same actions at half the cost.
    """

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        from rl_trainer.domains.minigrid.bot import ViewMemo

        self.env = env
        self._bot: Any = None
        self._views = ViewMemo(env.unwrapped)

    def _new_bot(self) -> Any:
        from rl_trainer.domains.minigrid.bot import fast_bot_class

        return fast_bot_class()(self.env.unwrapped)

    def reset(self) -> int | None:
        self._views.forget()
        self._bot = self._new_bot()
        return self._suggest(None)

    def step(self, action_taken: int) -> int | None:
        return self._suggest(action_taken)

    def _suggest(self, action_taken: int | None) -> int | None:
        if self._bot is None:
            return self.reset()
        try:
            return int(self._bot.replan(action_taken))
        except Exception:
            self._bot = self._new_bot()
            try:
                return int(self._bot.replan())
            except Exception:
                return None


WORD_VOCAB = 256
WORD_DIM = 32
MISSION_DIM = 64
HINT_DIM, AVAILABLE_DIM = 32, 16
"""``hint_input="embedding"``: the thesis's learned hint and availability embeddings."""
HintInput = Literal["flat", "embedding"]


def view_cnn(channels: int = 3) -> nn.Sequential:
    """The small CNN of the BabyAI/rl-starter-files agents over a Minigrid image, channels
    first: 64 features from the 7×7 view. Minigrid's image holds small indices, not
    intensities, so it takes them as they are (no /255). Plain torch, so that any training
    loop can use it (``examples/cleanrl_ppo.py``); torch is imported when it is called."""
    from torch import nn

    return nn.Sequential(
        nn.Conv2d(channels, 16, 2),
        nn.ReLU(),
        nn.MaxPool2d(2),
        nn.Conv2d(16, 32, 2),
        nn.ReLU(),
        nn.Conv2d(32, 64, 2),
        nn.ReLU(),
        nn.Flatten(),
    )


@cache
def features_extractor() -> type[BaseFeaturesExtractor]:
    """The policy's features: SB3's default for a 7×7×3 image is NatureCNN, which needs
    images of at least 36×36. This is the small CNN of the BabyAI/rl-starter-files agents
    for the image, a GRU over the mission's word ids when present, and every other key
    (direction, hint, hint availability) flattened, already one-hot where it is discrete
    (SB3's ``preprocess_obs`` does that). With ``hint_input="embedding"`` (the thesis's
    network) the hint is instead a learned 32-d embedding of its action and availability a
    learned 16-d embedding, both zeros when no hint is shown, concatenated after the CNN.
    Built on first use, so that torch is imported only with a model.
    """
    import torch
    from stable_baselines3.common.preprocessing import get_flattened_obs_dim
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
    from torch import nn

    class MinigridFeatures(BaseFeaturesExtractor):
        def __init__(self, observation_space: spaces.Dict, hint_input: HintInput = "flat") -> None:
            image = observation_space["image"]
            assert image.shape is not None
            # SB3 moves an image's channels first (VecTransposeImage); REINFORCE does not.
            self.channels_first = image.shape[0] in (1, 3, 4) and image.shape[-1] not in (
                1,
                3,
                4,
            )
            if self.channels_first:
                channels, width, height = image.shape
            else:
                width, height, channels = image.shape
            cnn = view_cnn(channels)
            with torch.no_grad():
                cnn_dim = int(cnn(torch.zeros(1, channels, width, height)).shape[1])
            embedded = hint_input == "embedding" and "hint" in observation_space.spaces
            # hint_grid is for the hint request alone: the agent keeps its own observation.
            own: tuple[str, ...] = ("image", "mission", HINT_GRID)
            if embedded:
                own += ("hint", "hint_available")
            others = [k for k in observation_space.spaces if k not in own]
            other_dim = sum(get_flattened_obs_dim(observation_space[k]) for k in others)
            has_mission = "mission" in observation_space.spaces
            hint_dim = HINT_DIM + AVAILABLE_DIM if embedded else 0
            super().__init__(
                observation_space,
                cnn_dim + other_dim + hint_dim + (MISSION_DIM if has_mission else 0),
            )
            self.cnn = cnn
            self.others = others
            self.embedded = embedded
            if embedded:
                self.hint_actions = len(ACTIONS)
                self.hint_embedding = nn.Embedding(self.hint_actions, HINT_DIM)
                self.available_embedding = nn.Embedding(2, AVAILABLE_DIM)
            if has_mission:
                self.words = nn.Embedding(WORD_VOCAB, WORD_DIM, padding_idx=0)
                self.gru = nn.GRU(WORD_DIM, MISSION_DIM, batch_first=True)
            self.has_mission = has_mission

        def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
            # Minigrid's image holds small indices, not intensities: no /255.
            image = observations["image"].float()
            if not self.channels_first:
                image = image.permute(0, 3, 1, 2)
            parts = [self.cnn(image)]
            parts += [observations[k].float().flatten(1) for k in self.others]
            if self.embedded:
                parts += self._hint_embeddings(observations)
            if self.has_mission:
                _, hidden = self.gru(
                    self.words(observations["mission"].long().clamp(0, WORD_VOCAB - 1))
                )
                parts.append(hidden[-1])
            return torch.cat(parts, dim=1)

        def _hint_embeddings(self, observations: dict[str, torch.Tensor]) -> list[torch.Tensor]:
            # Either encoding arrives one-hot here (SB3 one-hots a Discrete index, whose last
            # value means none); the action is its argmax over the actions' columns.
            hint = observations["hint"].float().flatten(1)[:, : self.hint_actions]
            available = observations["hint_available"].float().flatten(1)[:, :1]
            action = hint.argmax(dim=1)
            shown = (available > 0.5).long().squeeze(1)
            return [
                self.hint_embedding(action) * available,
                self.available_embedding(shown) * available,
            ]

    return MinigridFeatures


DOMAIN = TrainerDomain(
    name="minigrid",
    actions=ACTIONS,
    default_env="BabyAI-GoToObj-v0",
    owns_env=owns_env,
    env_factory=env_factory,
    state_of=state_of,
    goal_of=goal_of,
    features_extractor=features_extractor,
    env_options=MinigridOptions,
    hint_inputs=("flat", "embedding"),
    method_label=method_label,
    evaluator="rl_trainer.domains.minigrid.student_eval:evaluate",
    thesis="rl_trainer.domains.minigrid.thesis:COMPARISON",
    short_env=lambda env_id: env_id.removeprefix("BabyAI-").removesuffix("-v0"),
    eval_options=MinigridEvalOptions,
    wire_only_keys=(HINT_GRID,),
)
