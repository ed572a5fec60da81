"""The libraries' own checkers on what we build on them: PettingZoo's ``api_test`` and
``seed_test`` on the TicTacToe game our env wraps, and Gymnasium's ``check_env`` (with its
reset and step determinism checks and its ``env.spec.make()`` rebuild) on every env a domain
makes, bare and behind the hint wrapper with the oracle, a deterministic hint source."""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterator
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.vec_env import DummyVecEnv

from rl_trainer.core.hint_sources import OracleHints
from rl_trainer.core.wrappers import HintObservation
from rl_trainer.domains import TrainerDomain, get_domain
from rl_trainer.domains.dond import ENV_IDS as DOND_ENV_IDS
from rl_trainer.domains.dond import WireObservation
from rl_trainer.domains.minigrid import MinigridOptions
from rl_trainer.domains.tictactoe import TicTacToeOptions
from rl_trainer.domains.tictactoe.env import TicTacToeEnv

MINIGRID_ENVS = ("BabyAI-GoToObj-v0", "BabyAI-OpenDoor-v0", "BabyAI-PickupLoc-v0")


def envs() -> Iterator[Any]:
    """(domain, env id, options) for every env the results and the CLI's choices make."""
    for env_id in MINIGRID_ENVS:
        yield pytest.param("minigrid", env_id, MinigridOptions(), id=f"{env_id}-view")
        full = MinigridOptions(mission_tokens=True, observation="full")
        yield pytest.param("minigrid", env_id, full, id=f"{env_id}-full-mission")
        hinter = MinigridOptions(hint_view="full")  # the view, and the grid for the hinter
        yield pytest.param("minigrid", env_id, hinter, id=f"{env_id}-hint-view-full")
    for opponent in ("random", "heuristic", "minimax", "self"):
        options = TicTacToeOptions(opponent)
        yield pytest.param("tictactoe", "tictactoe_v3", options, id=f"tictactoe-{opponent}")
    for env_id in DOND_ENV_IDS:
        yield pytest.param("dond", env_id, None, id=env_id)
    yield pytest.param("text", "TextKeyDoor-v0", None, id="TextKeyDoor-v0")


def checked(env: gym.Env[Any, Any]) -> None:
    with warnings.catch_warnings():
        # Its advice (spaces' bounds, the env behind wrappers) is not a failed check.
        warnings.simplefilter("ignore", UserWarning)
        check_env(env, skip_render_check=True)


@pytest.mark.parametrize(("name", "env_id", "options"), list(envs()))
def test_gymnasium_checks_every_env_a_domain_makes(name: str, env_id: str, options: Any) -> None:
    env = get_domain(name).make_env(env_id, oracle=True, options=options)
    checked(env)


class OneHinted(gym.Env[dict[str, Any], Any]):
    """One env behind the hint wrapper, as a Gymnasium env (the wrapper is a VecEnv's)."""

    def __init__(self, make: Callable[[], gym.Env[Any, Any]], domain: TrainerDomain, encoding: str):
        self.venv = HintObservation(
            DummyVecEnv([make]), OracleHints(domain.actions), encoding=encoding, domain=domain
        )
        space = self.venv.observation_space
        assert isinstance(space, gym.spaces.Dict)
        self.observation_space = space
        self.action_space = self.venv.action_space

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None:
            self.venv.seed(seed)
        obs = self.venv.reset()
        assert isinstance(obs, dict)
        return {k: v[0] for k, v in obs.items()}, dict(self.venv.unwrapped.reset_infos[0])

    def step(self, action: Any) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        obs, rewards, dones, infos = self.venv.step(np.array([action]))
        assert isinstance(obs, dict)
        info = dict(infos[0])
        if dones[0]:
            truncated = bool(info.get("TimeLimit.truncated", False))
            final = info.pop("terminal_observation")
            return final, float(rewards[0]), not truncated, truncated, info
        return {k: v[0] for k, v in obs.items()}, float(rewards[0]), False, False, info


def hinted() -> Iterator[Any]:
    for param in envs():
        name, env_id, options = param.values
        encodings = ["onehot", "index", *(["structured"] if name == "dond" else [])]
        for encoding in encodings:
            yield pytest.param(name, env_id, options, encoding, id=f"{param.id}-{encoding}")


@pytest.mark.parametrize(("name", "env_id", "options", "encoding"), list(hinted()))
def test_gymnasium_checks_every_env_behind_oracle_hints(
    name: str, env_id: str, options: Any, encoding: str
) -> None:
    domain = get_domain(name)
    checked(
        OneHinted(lambda: domain.make_env(env_id, oracle=True, options=options), domain, encoding)
    )


def same_start(env: gym.Env[Any, Any], again: gym.Env[Any, Any]) -> None:
    obs, info = env.reset(seed=3)
    obs_again, info_again = again.reset(seed=3)
    assert sorted(obs) == sorted(obs_again)
    assert all(np.array_equal(obs[k], obs_again[k]) for k in obs)
    assert info["oracle_action"] == info_again["oracle_action"]


@pytest.mark.parametrize(
    ("name", "env_id", "options"), [p for p in envs() if p.values[0] == "minigrid"]
)
def test_a_spec_rebuilds_the_wrapped_env(name: str, env_id: str, options: Any) -> None:
    # TicTacToe's and DoND's envs are built directly, not by gymnasium.make: no spec.
    env = get_domain(name).make_env(env_id, oracle=True, options=options)
    assert env.spec is not None
    again = env.spec.make()
    assert again.spec == env.spec
    same_start(env, again)


def test_a_spec_rebuilds_the_dond_wire_observation() -> None:
    env_id = "hintrl-tests/DondEnv-v0"
    if env_id not in gym.registry:
        gym.register(
            env_id, entry_point="rl_trainer.domains.dond.env:DondEnv", kwargs={"oracle": True}
        )
    env = WireObservation(gym.make(env_id))
    assert env.spec is not None
    again = env.spec.make()
    assert isinstance(again, WireObservation)
    same_start(env, again)


def test_pettingzoo_api_test_on_the_tictactoe_game_we_wrap() -> None:
    from pettingzoo.test import api_test

    api_test(TicTacToeEnv().game, num_cycles=200)


def test_pettingzoo_seed_test_on_the_tictactoe_game_we_wrap() -> None:
    from pettingzoo.test import seed_test

    seed_test(lambda: TicTacToeEnv().game, num_cycles=200)
