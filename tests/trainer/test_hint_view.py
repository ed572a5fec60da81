"""The whole grid for the hinter (issue 37, item 3): ``--hint-view full`` sends the full grid
while the agent keeps its view; the grid is the request's state, so it has its own cache key
and the default keeps today's; and its prompt names what the view hides. (hint-eval's
comparison of the two is in ``test_evaluate.py``.)"""

from __future__ import annotations

import json
from typing import Any, cast

import msgspec
import numpy as np
import pytest
import tyro
from fastapi.testclient import TestClient
from pydantic import TypeAdapter

from hint_server.app import create_app
from hint_server.domains.minigrid import DOMAIN as SERVER_DOMAIN
from hint_server.prompts import render
from hint_server.settings import Settings
from hintrl_schemas import HintRequest, cache_key
from hintrl_schemas.cache_key import canonical_json, to_wire
from hintrl_schemas.domains import WireRequest
from hintrl_schemas.domains.minigrid import (
    SPEC,
    MinigridHintRequest,
    agent_cell,
    is_full_grid,
    visible_objects,
)
from rl_trainer.core.hint_sources import HintQuery
from rl_trainer.core.wrappers import HintObservation
from rl_trainer.domains.base import EnvSettings
from rl_trainer.domains.minigrid import (
    DOMAIN,
    HINT_GRID,
    MinigridOptions,
    env_factory,
    features_extractor,
    hint_request,
)
from rl_trainer.running.parts import make_vec_env
from rl_trainer.train import train_args
from tests.trainer.test_wrapper import Recorder

GOTO = "BabyAI-GoToObj-v0"
SEED = 1
"""GoToObj's seed 1: the agent faces north by the room's north wall, and the target (the
yellow key) is behind it, outside its 7×7 view."""
TODAYS_KEY = "hintrl:v1:1e7f32686b5dd371c144567c8d2258fa"
"""The key of that state's request (history ``left``, the default options) as the trainer
built it at da30358, before the setting existed."""
CONTEXT: dict[str, Any] = {"model_id": "mock-rules-v1", "template_version": "v1", "decoding": {}}

single = TypeAdapter(HintRequest)


def minigrid(request: dict[str, Any]) -> MinigridHintRequest:
    return MinigridHintRequest.model_validate(request)


def first_request(hint_view: str) -> tuple[dict[str, Any], dict[str, Any], Any]:
    """The wire request of GoToObj's seed 1 at reset, the agent's observation, and the env."""
    options = MinigridOptions(hint_view=hint_view)  # type: ignore[arg-type]
    env = env_factory(EnvSettings(GOTO, options=options))
    obs, info = env.reset(seed=SEED)
    return hint_request(obs, info["mission"], history=["left"]), obs, env


def key(request: dict[str, Any]) -> str:
    return cache_key(single.validate_python(request), **CONTEXT)


# The cache key ------------------------------------------------------------------------------


def test_the_default_keeps_todays_request_and_key() -> None:
    request, obs, _ = first_request("agent")
    assert HINT_GRID not in obs
    assert len(request["state"]["image"]) == 7
    assert key(request) == TODAYS_KEY


def test_the_full_grid_setting_changes_the_cache_key() -> None:
    view, _, _ = first_request("agent")
    full, obs, env = first_request("full")
    assert obs["image"].shape == (7, 7, 3)  # the agent keeps its view
    assert key(full) != key(view)
    state = minigrid(full).state
    assert is_full_grid(state)
    assert agent_cell(state) == tuple(int(c) for c in env.unwrapped.agent_pos)
    # The rest of the request is the same: only the state shows more.
    assert {k: v for k, v in full.items() if k != "state"} == {
        k: v for k, v in view.items() if k != "state"
    }


# The prompt ---------------------------------------------------------------------------------


def test_the_full_grid_prompt_names_the_target_outside_the_agents_view() -> None:
    view, _, _ = first_request("agent")
    full, _, _ = first_request("full")
    seen = MinigridHintRequest.model_validate(view)
    assert ("key", "yellow") not in {(o.kind, o.color) for o in visible_objects(seen.state)}
    assert "yellow key" not in SERVER_DOMAIN.encode(seen).lower()
    whole = MinigridHintRequest.model_validate(full)
    state = SERVER_DOMAIN.encode(whole)
    assert "Yellow key:" in state
    assert "behind" in state.split("Yellow key:")[1].splitlines()[0]  # where the view cannot see
    prompt = render(SPEC, whole)
    assert "whole grid" in prompt.prefix
    assert "Yellow key:" in prompt.suffix


def test_the_prompt_endpoint_shows_the_full_grid() -> None:
    full, _, _ = first_request("full")
    with TestClient(create_app(Settings(backend="mock"))) as client:
        response = client.post("/v1/prompt", json=full)
    assert response.status_code == 200
    assert "Yellow key:" in json.dumps(response.json())


# The wire -----------------------------------------------------------------------------------


def test_a_full_grid_request_round_trips_the_wire() -> None:
    full, _, _ = first_request("full")
    model = single.validate_python(full)
    wire = msgspec.json.decode(json.dumps(full), type=WireRequest)
    assert canonical_json(to_wire(model)) == canonical_json(wire)
    again = single.validate_json(msgspec.json.encode(wire))
    assert again == model
    assert cache_key(wire, **CONTEXT) == key(full)


# The trainer --------------------------------------------------------------------------------


def queries(hint_view: str) -> tuple[list[HintQuery], dict[str, np.ndarray]]:
    """The queries of one hinted reset of two envs, and the observation the agent gets."""
    args = train_args(env=GOTO, n_envs=2, hint_view=hint_view)
    source = Recorder()
    venv = HintObservation(make_vec_env(args, 0, oracle=False), source, domain=DOMAIN)
    obs = cast(dict[str, np.ndarray], venv.reset())
    venv.close()
    return source.queries[0], obs


def test_the_trainer_sends_the_full_grid_only_when_asked() -> None:
    asked, obs = queries("agent")
    assert all(len(q.state["image"]) == 7 for q in asked)
    assert not any(is_full_grid(minigrid(_request(q)).state) for q in asked)
    asked, full_obs = queries("full")
    assert all(len(q.state["image"]) == 8 for q in asked)  # GoToObj's room is 8×8
    assert all(is_full_grid(minigrid(_request(q)).state) for q in asked)
    assert full_obs["image"].shape == obs["image"].shape == (2, 7, 7, 3)


def _request(query: HintQuery) -> dict[str, Any]:
    return {"domain": query.domain, "state": query.state, "goal": query.goal}


def test_the_policy_does_not_read_the_hinters_grid() -> None:
    import torch
    from stable_baselines3.common.preprocessing import preprocess_obs

    args = train_args(env=GOTO, n_envs=1, hint_view="full")
    venv = make_vec_env(args, 0, oracle=False)
    space = venv.observation_space
    venv.close()
    assert HINT_GRID in space.spaces
    extractor = features_extractor()(space)
    without = features_extractor()(
        type(space)({k: v for k, v in space.spaces.items() if k != HINT_GRID})
    )
    assert extractor.features_dim == without.features_dim
    raw = {k: torch.as_tensor(np.asarray(v)[None]) for k, v in space.sample().items()}
    other = dict(raw, **{HINT_GRID: torch.zeros_like(raw[HINT_GRID])})
    with torch.no_grad():  # as SB3 feeds it: the direction one-hot
        one, two = (extractor(preprocess_obs(o, space)) for o in (raw, other))
    assert torch.equal(one, two)


def test_the_setting_is_a_train_flag_that_changes_the_run() -> None:
    from rl_trainer.running.checkpoints import RESUME_NEUTRAL
    from rl_trainer.running.settings import method_label, run_dir_for

    assert "hint_view" not in RESUME_NEUTRAL  # it changes the hints, so the run
    view, full = (train_args(hints="llm", hint_view=v) for v in ("agent", "full"))
    assert method_label(full) == method_label(view) + " full-grid hints"
    assert run_dir_for(view, 0) != run_dir_for(full, 0)  # never one folder for both
    assert train_args(hint_view="full").hint_view == "full"  # type: ignore[attr-defined]
    with pytest.raises(SystemExit):
        tyro.cli(type(train_args()), args=["--hint-view", "grid"])
