"""The Gymnasium vector wrapper over the toy walk, Minigrid and the text domain: the same
hints as the SB3 wrapper, through Gymnasium's vector API."""

from __future__ import annotations

import doctest
import socket
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from stable_baselines3.common.vec_env import DummyVecEnv

import rl_trainer.core.gym_vector
from hintrl_schemas import Hint, UnavailableReason
from rl_trainer.core.client import HintClient
from rl_trainer.core.gym_vector import HintVectorObservation, make_vector_env, per_env
from rl_trainer.core.hint_sources import HintQuery, OracleHints, ServerHints
from rl_trainer.core.schedule import HintSchedule, ScheduleConfig
from rl_trainer.core.wrappers import HintObservation
from rl_trainer.domains import TrainerDomain, get_domain
from tests.domains.toy.trainer import DOMAIN as WALK
from tests.helpers import free_port

LEFT, RIGHT = WALK.actions.index("left"), WALK.actions.index("right")


def walk_envs(
    n: int = 2, mode: AutoresetMode = AutoresetMode.NEXT_STEP, domain: TrainerDomain = WALK
) -> SyncVectorEnv:
    return make_vector_env(domain, None, n, oracle=True, autoreset_mode=mode)


def hinted(provider: Any = None, n: int = 2, **kwargs: Any) -> HintVectorObservation:
    mode = kwargs.pop("autoreset_mode", AutoresetMode.NEXT_STEP)
    return HintVectorObservation(
        walk_envs(n, mode), provider or OracleHints(WALK.actions), domain=WALK, **kwargs
    )


def test_the_docstring_example_runs() -> None:
    result = doctest.testmod(rl_trainer.core.gym_vector)
    assert result.attempted > 0
    assert result.failed == 0


def test_the_observation_gains_the_oracles_hint_and_its_availability() -> None:
    envs = hinted()
    space = envs.single_observation_space
    assert isinstance(space, gym.spaces.Dict)
    assert set(space.spaces) == {"cells", "hint", "hint_available"}
    obs, _ = envs.reset(seed=3)
    assert obs["hint"].shape == (2, 2)
    assert obs["hint_available"].tolist() == [[1.0], [1.0]]
    for i in range(2):
        position, goal = obs["cells"][i].argmax(axis=1)
        toward = RIGHT if goal > position else LEFT
        assert obs["hint"][i].tolist() == [float(a == toward) for a in range(2)]
    assert envs.observation_space.contains(obs)


def test_hints_are_withheld_between_the_k_th_steps_of_each_episode() -> None:
    envs = hinted(n=1, hint_every=3)
    obs, _ = envs.reset(seed=0)
    available = [obs["hint_available"][0, 0]]
    ends = []
    for t in range(30):
        obs, _, terminated, truncated, _ = envs.step(obs["hint"].argmax(axis=1))
        available.append(obs["hint_available"][0, 0])
        if terminated[0] or truncated[0]:
            ends.append(t + 1)
        if available[-1] == 0:
            assert obs["hint"][0].tolist() == [0.0, 0.0]  # neutral: all zeros
    # Hinted at steps 0, 3, 6… of each episode: the terminal row shows its last step's
    # hint, and the step after it (the reset) is the new episode's step 0, hinted.
    step_of_episode, expected = 0, [1.0]
    for t in range(1, 31):
        if t - 1 in ends:  # this row is the reset's
            step_of_episode = 0
        else:
            step_of_episode += 1
        if t in ends:
            expected.append(expected[-1] if (step_of_episode - 1) % 3 == 0 else 0.0)
        else:
            expected.append(1.0 if step_of_episode % 3 == 0 else 0.0)
    assert ends, "the walk ends episodes within 30 steps"
    assert available == expected
    assert envs.schedule.asked == int(sum(e for t, e in enumerate(expected) if t not in ends))


class Silent:
    """A server that takes connections and never answers."""

    def __init__(self) -> None:
        self.socket = socket.socket()
        self.socket.bind(("127.0.0.1", 0))
        self.socket.listen(16)
        self.url = f"http://127.0.0.1:{self.socket.getsockname()[1]}"

    def close(self) -> None:
        self.socket.close()


@pytest.fixture
def silent() -> Iterator[Silent]:
    server = Silent()
    yield server
    server.close()


@pytest.mark.parametrize("server", ["dead", "silent"])
def test_a_dead_or_silent_server_gives_the_neutral_hint_and_the_run_goes_on(
    server: str, silent: Silent
) -> None:
    url = f"http://127.0.0.1:{free_port()}" if server == "dead" else silent.url
    client = HintClient(url, timeout_s=0.05, breaker_reset_s=60.0)
    envs = hinted(ServerHints(client, options={}, deadline_ms=20))
    obs, _ = envs.reset(seed=0)
    episodes = 0
    for _ in range(40):
        assert obs["hint_available"].sum() == 0
        assert obs["hint"].sum() == 0
        obs, _, terminated, truncated, infos = envs.step(np.array([LEFT, RIGHT]))
        episodes += int(np.logical_or(terminated, truncated).sum())
        if "hint" in infos:  # absent where every env was resetting
            assert not infos["hint"]["available"][infos["_hint"]].any()
    assert episodes > 2
    assert sum(envs.unavailable.values()) == envs.schedule.asked > 0
    unreachable = UnavailableReason.unreachable.value
    if server == "dead":
        assert set(envs.unavailable) == {unreachable}
        # After three failed calls the breaker rests: the rest are not even sent.
        assert client.stats.sent == 3
    else:  # each call waits out its timeout, until the breaker rests (not sent: unreachable)
        assert set(envs.unavailable) == {UnavailableReason.timeout.value, unreachable}
        assert client.stats.failures["timeout"] >= 3
    client.close()


def test_a_failing_source_is_the_neutral_hint() -> None:
    class Broken:
        needs_oracle = False

        def hints(self, queries: Sequence[HintQuery]) -> list[Hint]:
            raise RuntimeError("source down")

    envs = hinted(Broken())
    obs, _ = envs.reset(seed=0)
    assert obs["hint_available"].sum() == 0
    obs, *_ = envs.step(np.array([LEFT, LEFT]))
    assert obs["hint_available"].sum() == 0
    assert envs.unavailable == {UnavailableReason.backend_error.value: 4}


def test_infos_say_whether_the_hint_was_followed_and_each_episodes_shares() -> None:
    envs = hinted(n=1)
    obs, _ = envs.reset(seed=0)
    wrong = 1 - int(obs["hint"][0].argmax())
    obs, _, *_, infos = envs.step(np.array([wrong]))
    assert infos["hint"]["available"].tolist() == [True]
    assert infos["hint"]["followed"].tolist() == [False]
    for _ in range(20):
        obs, _, terminated, truncated, infos = envs.step(obs["hint"].argmax(axis=1))
        if terminated[0] or truncated[0]:
            break
    assert infos["_hint_episode"].tolist() == [True]
    steps = round(1 / (1 - infos["hint_episode"]["followed"][0]))  # one step not followed
    assert infos["hint_episode"]["available"].tolist() == [1.0]
    assert steps >= 2
    # The next step resets the env: no action was taken, so no hint info for it.
    _, _, *_, infos = envs.step(np.array([LEFT]))
    assert "_hint" not in infos or not infos["_hint"][0]


# The same states as the SB3 wrapper ----------------------------------------------------------


def policy(seed: int, n: int) -> Callable[[int, np.ndarray], int]:
    """Each env's actions: the hint where one is shown, else and sometimes instead a draw of
    that env's own generator (drawn only when the env acts, so both APIs see the same)."""
    rngs = [np.random.default_rng([seed, i]) for i in range(n)]

    def act(i: int, row: np.ndarray) -> int:
        draw = rngs[i].random()
        if row.sum() > 0 and draw < 0.7:
            return int(row.argmax())
        return int(rngs[i].integers(len(WALK.actions)))

    return act


def sb3_rows(make: Callable[[], Any], steps: int, seed: int, **kwargs: Any) -> list[list[Any]]:
    """Per env, every observation it showed (terminal ones included), and each episode's
    hint shares, through the SB3 wrapper."""
    venv = HintObservation(DummyVecEnv([make] * 2), OracleHints(WALK.actions), **kwargs)
    venv.seed(seed)
    obs = venv.reset()
    assert isinstance(obs, dict)
    rows: list[list[Any]] = [[_row(obs, i)] for i in range(2)]
    act = policy(seed, 2)
    for _ in range(steps):
        actions = np.array([act(i, obs["hint"][i]) for i in range(2)])
        obs, _, dones, infos = venv.step(actions)
        assert isinstance(obs, dict)
        for i in range(2):
            if dones[i]:
                terminal = infos[i]["terminal_observation"]
                rows[i].append(_row({k: v[None] for k, v in terminal.items()}, 0))
                rows[i].append(infos[i]["hint_episode"])
            rows[i].append(_row(obs, i))
    return rows


def gym_rows(envs: gym.vector.VectorEnv, steps: int, seed: int, **kwargs: Any) -> list[list[Any]]:
    """The same through the Gymnasium wrapper, in either autoreset mode."""
    wrapped = HintVectorObservation(envs, OracleHints(WALK.actions), **kwargs)
    obs, _ = wrapped.reset(seed=seed)
    rows: list[list[Any]] = [[_row(obs, i)] for i in range(2)]
    act = policy(seed, 2)
    resetting = np.zeros(2, dtype=bool)
    same_step = wrapped.autoreset_mode == AutoresetMode.SAME_STEP
    for _ in range(steps):
        actions = np.array([0 if resetting[i] else act(i, obs["hint"][i]) for i in range(2)])
        obs, _, terminated, truncated, infos = wrapped.step(actions)
        ended = np.logical_or(terminated, truncated)
        for i in range(2):
            if resetting[i]:
                rows[i].append(_row(obs, i))  # the new episode's first
                continue
            if ended[i] and same_step:
                rows[i].append(_row({k: v[None] for k, v in infos["final_obs"][i].items()}, 0))
            else:
                rows[i].append(_row(obs, i))
            if ended[i]:
                shares = {k: infos["hint_episode"][k][i].item() for k in ("available", "followed")}
                if np.isnan(shares["followed"]):
                    shares["followed"] = None
                rows[i].append(shares)
                if same_step:
                    rows[i].append(_row(obs, i))
        resetting = ended & (not same_step)
    return rows


def _row(obs: Any, i: int) -> tuple[Any, ...]:
    return tuple(
        np.asarray(obs[k][i], dtype=np.float64).round(6).tobytes()
        for k in sorted(obs)
        if k != "mission"
    )


def _prefix_equal(a: list[list[Any]], b: list[list[Any]]) -> None:
    for env_a, env_b in zip(a, b, strict=True):
        n = min(len(env_a), len(env_b))
        assert n > 40
        assert env_a[:n] == env_b[:n]


@pytest.mark.parametrize("autoreset", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@pytest.mark.parametrize(
    "settings",
    [{}, {"hint_every": 3}, {"hint_every": 2, "mode": "hold"}, {"encoding": "index"}],
    ids=["f1", "f3", "hold", "index"],
)
def test_its_observations_equal_the_sb3_wrappers_for_the_same_seeds(
    autoreset: AutoresetMode, settings: dict[str, Any]
) -> None:
    def make() -> gym.Env[Any, Any]:
        return WALK.make_env(oracle=True)

    sb3 = sb3_rows(make, 60, seed=7, domain=WALK, **settings)
    ours = gym_rows(walk_envs(2, autoreset), 60, seed=7, domain=WALK, **settings)
    _prefix_equal(sb3, ours)
    assert sum(isinstance(r, dict) for r in sb3[0]) >= 3  # several episodes ended


def test_with_the_hint_probability_the_draws_match_too() -> None:
    """SAME_STEP returns every row live, so the schedule draws as under SB3."""

    def schedule() -> HintSchedule:
        return HintSchedule(ScheduleConfig(probability=0.5), len(WALK.actions), seed=1)

    def make() -> gym.Env[Any, Any]:
        return WALK.make_env(oracle=True)

    sb3 = sb3_rows(make, 60, seed=2, domain=WALK, schedule=schedule())
    envs = walk_envs(2, AutoresetMode.SAME_STEP)
    ours = gym_rows(envs, 60, seed=2, domain=WALK, schedule=schedule())
    _prefix_equal(sb3, ours)
    assert any(r[2] == np.zeros(1).tobytes() for r in sb3[0] if isinstance(r, tuple))


def test_on_minigrid_too_with_the_bot_as_the_oracle() -> None:
    """Real BabyAI levels, step for step (SAME_STEP resets as SB3 does), terminal rows too."""
    minigrid = get_domain("minigrid")

    def make() -> gym.Env[Any, Any]:
        return minigrid.make_env("BabyAI-GoToObj-v0", oracle=True)

    oracle = OracleHints(minigrid.actions)
    venv = HintObservation(DummyVecEnv([make] * 2), oracle, domain=minigrid, hint_every=2)
    venv.seed(5)
    sb3_obs = venv.reset()
    envs = make_vector_env(
        minigrid, "BabyAI-GoToObj-v0", 2, oracle=True, autoreset_mode=AutoresetMode.SAME_STEP
    )
    ours = HintVectorObservation(envs, oracle, domain=minigrid, hint_every=2)
    gym_obs, _ = ours.reset(seed=5)
    keys = ("image", "direction", "hint", "hint_available")
    ended_episodes = 0
    for _ in range(80):
        assert isinstance(sb3_obs, dict)
        for key in keys:
            assert np.array_equal(sb3_obs[key], gym_obs[key]), key
        actions = np.asarray(sb3_obs["hint"]).argmax(axis=1)
        actions[sb3_obs["hint_available"][:, 0] == 0] = 2  # forward
        sb3_obs, _, dones, sb3_infos = venv.step(actions)
        gym_obs, _, terminated, truncated, infos = ours.step(actions)
        assert np.logical_or(terminated, truncated).tolist() == list(dones)
        for i in np.flatnonzero(dones):
            terminal = sb3_infos[i]["terminal_observation"]
            for key in keys:
                assert np.array_equal(terminal[key], infos["final_obs"][i][key]), key
            ended_episodes += 1
    assert ours.quality.pairs == venv.quality.pairs
    assert sum(ours.quality.pairs.values()) > 40
    assert ended_episodes >= 4


# Hold on a domain whose actions change from state to state ---------------------------------


class Naming:
    """A text source that hints the command ``name`` wherever it is admissible."""

    needs_oracle = False

    def __init__(self, name: str) -> None:
        self.name = name

    def hints(self, queries: Sequence[HintQuery]) -> list[Hint]:
        out = []
        for q in queries:
            commands = list(q.state["admissible"])
            index = commands.index(self.name)
            out.append(Hint(action=index, action_name=f"c{index}", available=True, source="model"))
        return out


def _text_seed_with_the_key_in_the_hall() -> int:
    from rl_trainer.domains.text.demo import KeyDoorEnv

    env = KeyDoorEnv()
    for seed in range(20):
        env.reset(seed=seed)
        if env.key_at == "hall":
            return seed
    raise AssertionError("no seed puts the key in the hall")


def _held_commands(adapter: str, source: Any, plays: Sequence[str]) -> list[str | None]:
    """The command each observation's hint names, in hold mode with one hint an episode."""
    from rl_trainer.domains.text.wrapper import admissible_of

    text = get_domain("text")
    seed = _text_seed_with_the_key_in_the_hall()
    kwargs: dict[str, Any] = {"domain": text, "mode": "hold", "hint_every": 20}
    if adapter == "sb3":
        venv = HintObservation(DummyVecEnv([lambda: text.make_env(oracle=True)]), source, **kwargs)
        venv.seed(seed)
        obs: Any = venv.reset()
    else:
        envs = make_vector_env(text, None, 1, oracle=True)
        ours = HintVectorObservation(envs, source, **kwargs)
        obs, _ = ours.reset(seed=seed)

    def named(obs: Any) -> str | None:
        if obs["hint_available"][0, 0] == 0:
            return None
        return admissible_of(obs, 0)[int(obs["hint"][0].argmax())]

    seen = [named(obs)]
    for command in plays:
        action = np.array([list(admissible_of(obs, 0)).index(command)])
        obs = venv.step(action)[0] if adapter == "sb3" else ours.step(action)[0]
        seen.append(named(obs))
    return seen


@pytest.mark.parametrize("adapter", ["sb3", "gymnasium"])
def test_a_held_text_hint_follows_its_command_to_its_new_slot(adapter: str) -> None:
    """``look`` is slot 2 at first and slot 3 once the door is open (``go through the door``
    sorts first): the held hint must still name ``look``, not ``inventory``."""
    plays = ["take the key", "unlock the door with the key", "open the door"]
    assert _held_commands(adapter, Naming("look"), plays) == ["look"] * 4


@pytest.mark.parametrize("adapter", ["sb3", "gymnasium"])
def test_a_held_text_hint_ends_when_its_command_is_gone(adapter: str) -> None:
    """The oracle's first hint is ``take the key``; once taken, its slot holds another
    command, which the hold must not name."""
    seen = _held_commands(adapter, OracleHints(get_domain("text").actions), ["take the key"])
    assert seen == ["take the key", None]


# The API's edges ---------------------------------------------------------------------------


def test_a_vector_env_that_does_not_reset_its_envs_is_refused() -> None:
    envs = walk_envs(1, AutoresetMode.DISABLED)
    with pytest.raises(ValueError, match="NEXT_STEP or SAME_STEP"):
        HintVectorObservation(envs, OracleHints(WALK.actions), domain=WALK)


def test_batched_infos_come_back_per_env_with_their_masks() -> None:
    infos = {
        "a": np.array([1, 0]),
        "_a": np.array([True, False]),
        "sub": {"b": np.array([0.5, 2.0]), "_b": np.array([False, True])},
        "_sub": np.array([False, True]),
    }
    assert per_env(infos, 2) == [{"a": 1}, {"sub": {"b": 2.0}}]
    assert type(per_env(infos, 2)[0]["a"]) is int


def test_the_oracles_none_does_not_break_gymnasiums_batching() -> None:
    """An oracle with no answer (None) beside another env's action: Gymnasium's info
    batching would fail on it; make_vector_env's envs leave the key out."""

    class Sometimes(gym.Wrapper[Any, Any, Any, Any]):
        def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
            obs, info = self.env.reset(**kwargs)
            return obs, info | {"oracle_action": None if kwargs.get("seed") == 1 else 0}

    from rl_trainer.core.gym_vector import BatchableInfo

    envs = SyncVectorEnv([lambda: BatchableInfo(Sometimes(WALK.make_env())) for _ in range(2)])
    wrapped = HintVectorObservation(envs, OracleHints(WALK.actions), domain=WALK)
    obs, _ = wrapped.reset(seed=0)  # env 0 gets seed 0 (an answer), env 1 seed 1 (None)
    assert obs["hint_available"].tolist() == [[1.0], [0.0]]
    assert wrapped.unavailable == {UnavailableReason.backend_error.value: 1}


def test_the_uncertainty_schedule_judges_only_the_rows_that_go_on() -> None:
    """NEXT_STEP: a row that ends an episode is neither judged by the policy nor asked."""
    seen: list[int] = []

    def entropy(obs: Any, masks: Any) -> np.ndarray:
        assert not obs["hint_available"].any()  # judged on the neutral hint
        seen.append(len(obs["cells"]))
        return np.ones(len(obs["cells"]))  # unsure everywhere: every due row is asked

    config = ScheduleConfig(kind="uncertainty", threshold=0.5)
    schedule = HintSchedule(config, len(WALK.actions))
    schedule.set_policy(entropy)
    envs = hinted(n=2, schedule=schedule)
    obs, _ = envs.reset(seed=0)
    assert seen == [2]
    for _ in range(100):
        obs, _, terminated, truncated, _ = envs.step(np.array([LEFT, LEFT]))
        ended = np.logical_or(terminated, truncated)
        if ended.any() and not ended.all():
            break
    else:
        pytest.fail("no step ended one env's episode and not the other's")
    assert seen[-1] == 1
    assert obs["hint_available"][~ended].tolist() == [[1.0]]
