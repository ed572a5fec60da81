"""The hint wrapper over toy envs and real Minigrid envs."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

from hintrl_schemas import Hint
from hintrl_schemas.domains.minigrid import ACTIONS
from rl_trainer.core.hint_sources import HintQuery, OracleHints
from rl_trainer.core.wrappers import HintObservation
from rl_trainer.domains.minigrid import make_env
from tests.trainer.toy_env import ToyGrid

FORWARD = ACTIONS.index("forward")


class Recorder:
    """A hint source that records its queries and hints the action ``left``."""

    needs_oracle = False

    def __init__(self, fail: bool = False) -> None:
        self.queries: list[list[HintQuery]] = []
        self.fail = fail

    def hints(self, queries: Sequence[HintQuery]) -> list[Hint]:
        self.queries.append(list(queries))
        if self.fail:
            raise RuntimeError("source down")
        return [
            Hint(action=0, action_name="left", available=True, source="oracle") for _ in queries
        ]


def toy_venv(n: int = 2, length: int = 4) -> VecEnv:
    return DummyVecEnv([lambda: ToyGrid(length)] * n)


def step(venv: VecEnv, action: int = FORWARD) -> tuple[Any, Any, Any, Any]:
    return venv.step(np.full(venv.num_envs, action))


def test_the_observation_gains_a_one_hot_hint_and_its_availability() -> None:
    venv = HintObservation(toy_venv(), OracleHints(ACTIONS))
    space = venv.observation_space
    assert isinstance(space, spaces.Dict)
    assert set(space.spaces) == {"image", "direction", "hint", "hint_available"}
    obs = venv.reset()
    assert isinstance(obs, dict)
    assert obs["hint"].shape == (2, len(ACTIONS))
    assert obs["hint_available"].shape == (2, 1)
    assert obs["hint"][:, FORWARD].tolist() == [1.0, 1.0]
    assert obs["hint"].sum() == 2
    assert space.contains({k: v[0] for k, v in obs.items()})


def test_the_index_encoding_uses_one_past_the_last_action_for_none() -> None:
    venv = HintObservation(toy_venv(), OracleHints(ACTIONS), encoding="index", hint_every=2)
    assert venv.observation_space["hint"] == spaces.Discrete(len(ACTIONS) + 1)  # type: ignore[index]
    obs = venv.reset()
    assert obs["hint"].tolist() == [FORWARD, FORWARD]  # type: ignore[call-overload]
    obs, *_ = step(venv)
    assert obs["hint"].tolist() == [len(ACTIONS)] * 2


def test_hints_come_every_k_steps_and_the_count_restarts_with_each_episode() -> None:
    source = Recorder()
    venv = HintObservation(toy_venv(n=1, length=5), source, hint_every=3)
    available = [float(venv.reset()["hint_available"][0, 0])]  # type: ignore[call-overload]
    for _ in range(9):
        obs, *_ = step(venv)
        available.append(float(obs["hint_available"][0, 0]))
    # steps of the episode: 0 1 2 3 4 | 0 1 2 3 4
    assert available == [1, 0, 0, 1, 0, 1, 0, 0, 1, 0]
    assert len(source.queries) == 4
    zeros = np.zeros(len(ACTIONS))
    assert np.array_equal(obs["hint"][0], zeros)  # neutral between queries: all zeros


def test_one_batched_query_per_step_for_the_envs_that_are_due() -> None:
    source = Recorder()
    venv = HintObservation(toy_venv(n=3), source, hint_every=2)
    venv.reset()
    assert [q.env_index for q in source.queries[0]] == [0, 1, 2]
    step(venv)
    assert len(source.queries) == 1  # nobody due at step 1
    step(venv)
    assert len(source.queries) == 2
    assert source.queries[1][0].goal == "go to the red ball"


def test_the_history_holds_the_last_p_actions_and_restarts_with_each_episode() -> None:
    source = Recorder()
    venv = HintObservation(toy_venv(n=1, length=4), source, history=2)
    venv.reset()
    for action in ("left", "right", "pickup", "drop"):  # the 4th ends the episode
        step(venv, ACTIONS.index(action))
    histories = [q[0].history for q in source.queries]
    assert histories == [(), ("left",), ("left", "right"), ("right", "pickup"), ()]


@pytest.mark.parametrize(("every", "available"), [(1, 1.0), (2, 0.0)])
def test_the_terminal_observation_shows_the_hint_of_the_last_step(
    every: int, available: float
) -> None:
    """PPO bootstraps a truncated episode from it: at f=1 it must not be the neutral hint,
    an input the network never sees at any other step."""
    venv = HintObservation(toy_venv(n=1, length=2), Recorder(), hint_every=every)
    venv.reset()
    step(venv)  # at f=2 the second step is not hinted: its terminal state shows no hint
    _, _, dones, infos = step(venv)
    assert dones[0]
    terminal = infos[0]["terminal_observation"]
    assert set(terminal) == {"image", "direction", "hint", "hint_available"}
    assert terminal["hint"].shape == (len(ACTIONS),)
    assert terminal["hint_available"].tolist() == [available]
    assert terminal["hint"].tolist() == ([1.0] + [0.0] * 6 if available else [0.0] * 7)
    assert venv.observation_space.contains(terminal)


def test_a_failing_source_gives_neutral_hints_and_training_goes_on() -> None:
    venv = HintObservation(toy_venv(), Recorder(fail=True))
    obs = venv.reset()
    assert obs["hint_available"].tolist() == [[0.0], [0.0]]  # type: ignore[call-overload]
    obs, *_ = step(venv)
    assert obs["hint"].sum() == 0


def test_invalid_actions_from_a_source_never_reach_the_agent() -> None:
    class Broken(Recorder):
        def hints(self, queries: Sequence[HintQuery]) -> list[Hint]:
            return [Hint(action=99, available=True, source="oracle") for _ in queries]

    obs = HintObservation(toy_venv(), Broken()).reset()
    assert obs["hint"].sum() == 0  # type: ignore[call-overload]


def test_hold_mode_repeats_the_last_hint_between_queries() -> None:
    venv = HintObservation(toy_venv(n=1, length=10), Recorder(), hint_every=3, mode="hold")
    venv.reset()
    obs, *_ = step(venv)
    assert obs["hint_available"][0, 0] == 1.0
    assert obs["hint"][0, 0] == 1.0  # still "left"


def test_infos_say_whether_the_agent_followed_the_hint() -> None:
    venv = HintObservation(toy_venv(n=1, length=2), OracleHints(ACTIONS))
    venv.reset()
    _, _, _, infos = step(venv, FORWARD)  # followed
    assert infos[0]["hint"] == {"available": True, "followed": True}
    _, _, dones, infos = step(venv, 0)  # not followed; the episode ends
    assert dones[0]
    assert infos[0]["hint_episode"] == {"available": 1.0, "followed": 0.5}


@pytest.mark.slow
def test_it_works_over_subprocesses_with_real_minigrid_envs() -> None:
    factory = [lambda: make_env("BabyAI-GoToObj-v0", oracle=True)] * 2
    venv = HintObservation(SubprocVecEnv(factory), OracleHints(ACTIONS), hint_every=2)
    try:
        venv.seed(0)
        obs = venv.reset()
        assert obs["image"].shape == (2, 7, 7, 3)  # type: ignore[call-overload]
        assert obs["hint_available"].tolist() == [[1.0], [1.0]]  # type: ignore[call-overload]
        for _ in range(30):
            obs, _, dones, infos = venv.step(obs["hint"].argmax(1))  # type: ignore[call-overload]
            for i, done in enumerate(dones):
                if done:
                    assert infos[i]["terminal_observation"]["hint"].shape == (len(ACTIONS),)
            assert venv.observation_space.contains({k: v[0] for k, v in obs.items()})  # type: ignore[union-attr]
    finally:
        venv.close()


@pytest.mark.parametrize(
    "env_id", ["BabyAI-GoToObj-v0", "BabyAI-OpenDoor-v0", "BabyAI-PickupLoc-v0"]
)
def test_following_the_oracle_solves_the_episode(env_id: str) -> None:
    venv = HintObservation(
        DummyVecEnv([lambda: make_env(env_id, oracle=True)]), OracleHints(ACTIONS)
    )
    solved = 0
    for seed in range(5):
        venv.seed(seed)
        obs = venv.reset()
        for _ in range(128):
            obs, rewards, dones, _ = venv.step(obs["hint"].argmax(1))  # type: ignore[call-overload]
            if dones[0]:
                solved += rewards[0] > 0
                break
    assert solved == 5


def test_pickuploc_resets_keep_the_terminal_quiet(capsys: pytest.CaptureFixture[str]) -> None:
    env = make_env("BabyAI-PickupLoc-v0")
    for seed in range(30):  # seeds 0-29 make BabyAI print "Sampling rejected" a few times
        env.reset(seed=seed)
    assert "Sampling rejected" not in capsys.readouterr().out


def test_mission_words_get_the_same_ids_in_every_env() -> None:
    first, second = (
        make_env("BabyAI-GoToObj-v0", mission_tokens=True),
        make_env("BabyAI-OpenDoor-v0", mission_tokens=True),
    )
    second.reset(seed=5)  # another env has seen other missions first
    a, info_a = first.reset(seed=1)
    b, info_b = make_env("BabyAI-GoToObj-v0", mission_tokens=True).reset(seed=1)
    assert info_a["mission"] == info_b["mission"]
    assert np.array_equal(a["mission"], b["mission"])
    assert first.observation_space.contains(a)
    words = info_a["mission"].split()
    assert np.count_nonzero(a["mission"]) == len(words)
    c, info_c = second.reset(seed=0)
    shared = set(words) & set(info_c["mission"].split())
    for word in shared:  # e.g. "the"
        assert (
            a["mission"][words.index(word)] == c["mission"][info_c["mission"].split().index(word)]
        )
