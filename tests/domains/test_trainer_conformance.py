"""Every registered trainer domain keeps the promises the trainer's core relies on."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import orjson
import pytest
from pydantic import TypeAdapter
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecMonitor

from hintrl_schemas import DOMAINS, HintRequest
from rl_trainer.core.hint_sources import OracleHints
from rl_trainer.core.wrappers import HintObservation
from rl_trainer.domains import TrainerDomain, domain_for_env, domain_names, get_domain
from rl_trainer.domains.base import wire_request
from rl_trainer.running.runlog import EpisodeLog

REQUESTS: TypeAdapter[Any] = TypeAdapter(HintRequest)


@pytest.fixture(params=domain_names())
def domain(request: pytest.FixtureRequest) -> TrainerDomain:
    return get_domain(request.param)


@pytest.fixture
def venv(domain: TrainerDomain) -> Iterator[VecEnv]:
    venv = DummyVecEnv([lambda: domain.make_env(oracle=True)] * 2)
    venv.seed(0)
    yield venv
    venv.close()


def oracle_of(venv: VecEnv, i: int, dones: Any = None, infos: Any = None) -> Any:
    info = venv.reset_infos[i] if infos is None or dones[i] else infos[i]
    return info["oracle_action"], info


def test_the_domain_is_known_to_the_wire_contract_with_the_same_actions(
    domain: TrainerDomain,
) -> None:
    assert domain.name in DOMAINS
    assert tuple(DOMAINS[domain.name].actions) == domain.actions
    assert domain_for_env(domain.default_env) is domain


def test_state_of_a_real_observation_is_a_valid_request(
    domain: TrainerDomain, venv: VecEnv
) -> None:
    obs = venv.reset()
    assert isinstance(obs, dict)
    for i in range(venv.num_envs):
        _, info = oracle_of(venv, i)
        request = wire_request(
            domain.name,
            domain.state_of(obs, i),
            domain.goal_of(info),
            history=[domain.actions[0]],
        )
        # What the client sends is JSON: validate that, as the server does.
        parsed = REQUESTS.validate_json(orjson.dumps(request))
        assert parsed.domain == domain.name
        assert isinstance(parsed, DOMAINS[domain.name].request_model)


def test_the_oracle_answers_a_legal_action_at_every_step(
    domain: TrainerDomain, venv: VecEnv
) -> None:
    obs = venv.reset()
    dones, infos = None, None
    for _ in range(40):
        actions = []
        for i in range(venv.num_envs):
            action, info = oracle_of(venv, i, dones, infos)
            assert isinstance(action, int)
            assert 0 <= action < len(domain.actions)
            mask = domain.action_mask(info)
            if mask is not None:
                assert mask[action], (action, mask)
            actions.append(action)
        obs, _, dones, infos = venv.step(np.array(actions))
    assert isinstance(obs, dict)


def test_success_is_read_from_the_final_infos_is_success(
    domain: TrainerDomain, venv: VecEnv, tmp_path: Path
) -> None:
    monitored = VecMonitor(HintObservation(venv, OracleHints(domain.actions), domain=domain))
    log = EpisodeLog(tmp_path / "episodes.csv")
    obs = monitored.reset()
    ends: list[bool] = []
    for _ in range(400):
        assert isinstance(obs, dict)
        # Follow the hint, which is the oracle's action.
        obs, _, dones, infos = monitored.step(np.argmax(obs["hint"], axis=1))
        log.on_step(0, infos)
        for i in np.flatnonzero(dones):
            assert isinstance(infos[i]["is_success"], bool)
            ends.append(infos[i]["is_success"])
        if len(ends) >= 6:
            break
    log.close()
    assert [e.success for e in log.episodes] == ends
    assert any(ends), "following the oracle never succeeded"


def test_the_hint_encoders_and_the_features_fit_the_observation(
    domain: TrainerDomain, venv: VecEnv
) -> None:
    import torch
    from stable_baselines3.common.preprocessing import preprocess_obs

    for encoding in domain.hint_encoders:
        wrapped = HintObservation(
            venv, OracleHints(domain.actions), encoding=encoding, domain=domain
        )
        obs = wrapped.reset()
        assert isinstance(obs, dict)
        space = wrapped.observation_space
        assert space.contains({k: v[0] for k, v in obs.items()})
        features = domain.features_extractor()(space)
        tensors = preprocess_obs(
            {k: torch.as_tensor(v) for k, v in obs.items()}, space, normalize_images=False
        )
        assert isinstance(tensors, dict)
        assert features(tensors).shape == (venv.num_envs, features.features_dim)
