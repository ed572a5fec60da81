"""The generic text domain (issue 29): candidates per request, an answer outside them
neutral, the cache key covering the candidates, the mock's word-overlap rule, the mask
following the admissible commands, commands (not slots) in the history, a short hinted
training run, and ``examples/own_env.py`` at a small budget."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import numpy as np
import pytest
from fastapi.testclient import TestClient
from pydantic import TypeAdapter, ValidationError
from stable_baselines3.common.vec_env import DummyVecEnv

from hint_server.app import create_app
from hint_server.backends import BackendAnswer
from hint_server.domains.text import DOMAIN as SERVER
from hint_server.parsing import parse_answer
from hint_server.prompts import render
from hint_server.settings import Settings
from hintrl_schemas import DOMAINS, HintRequest, cache_key
from hintrl_schemas.domains.text import EXAMPLE, MAX_COMMANDS, TextHintRequest, overlap_rule
from rl_trainer.core.hint_sources import OracleHints
from rl_trainer.core.wrappers import HintObservation
from rl_trainer.domains import get_domain
from rl_trainer.domains.text import state_of
from rl_trainer.domains.text.wrapper import WASTED_TURN

ROOT = Path(__file__).parents[2]
SPEC = DOMAINS["text"]
TRAINER = get_domain("text")
REQUESTS: TypeAdapter[Any] = TypeAdapter(HintRequest)
SVG = {"svg": "http://www.w3.org/2000/svg"}
CONTEXT: dict[str, Any] = {"model_id": "m", "template_version": "t", "decoding": {}}


def request(admissible: list[str], goal: str = EXAMPLE["goal"]) -> TextHintRequest:
    body = json.loads(json.dumps(EXAMPLE))
    body["state"]["admissible"] = admissible
    body["goal"] = goal
    parsed: TextHintRequest = REQUESTS.validate_python(body)
    return parsed


def test_each_request_offers_its_own_commands_and_an_answer_is_its_index() -> None:
    first = request(["go north", "take brass key from table"])
    second = request(["open chest", "go south", "take brass key from table"])
    assert render(SPEC, first).allowed_answers == ("go north", "take brass key from table")
    assert render(SPEC, second).allowed_answers == tuple(second.state.admissible)
    assert "- open chest" in render(SPEC, second).suffix
    answer = BackendAnswer("Answer: Take  Brass key from table.")
    one, two = parse_answer(SPEC, first, answer), parse_answer(SPEC, second, answer)
    assert one is not None
    assert two is not None
    assert (one.action, one.action_name) == (1, "c1")
    assert (two.action, two.action_name) == (2, "c2")


@pytest.mark.parametrize(
    "text", ["open chest", "take key", "c1", "1", "go north and take the key", ""]
)
def test_an_answer_outside_the_requests_commands_is_no_action(text: str) -> None:
    assert parse_answer(SPEC, request(["go north", "take brass key"]), BackendAnswer(text)) is None


def test_the_server_answers_the_mock_rule_and_never_a_command_it_was_not_offered() -> None:
    goal = "Unlock the chest with the brass key."
    bodies = [
        {**EXAMPLE, "goal": goal},
        {**EXAMPLE, "goal": goal, "state": {**EXAMPLE["state"], "admissible": ["look"]}},
    ]
    with TestClient(create_app(Settings(backend="mock"))) as client:
        hints = client.post("/v1/hints", json={"requests": bodies}).json()["hints"]
    # The first list's best overlap with the goal is "take brass key from table" (brass, key).
    assert [(h["action"], h["action_name"], h["source"]) for h in hints] == [
        (2, "c2", "mock"),
        (0, "c0", "mock"),
    ]


def test_the_prompt_lab_shows_a_text_state_and_its_candidates() -> None:
    with TestClient(create_app(Settings(backend="mock"))) as client:
        listed = client.get("/ui/domains").json()["domains"]
        prompt = client.post("/v1/prompt", json=EXAMPLE).json()
        picture = client.post("/ui/state.svg", json=EXAMPLE).text
    assert "text" in [d["name"] for d in listed]
    cells = ElementTree.fromstring(picture).findall(".//svg:g[@class='cell']", SVG)
    assert [c.get("data-command") for c in cells] == EXAMPLE["state"]["admissible"]
    assert [c.get("data-slot") for c in cells] == ["c0", "c1", "c2", "c3"]
    assert prompt["allowed_answers"] == EXAMPLE["state"]["admissible"]
    assert EXAMPLE["state"]["observation"].splitlines()[1] in prompt["prompt"]
    assert all(f"- {c}" in prompt["prompt"] for c in EXAMPLE["state"]["admissible"])


def test_the_cache_key_changes_with_the_candidates() -> None:
    base = request(["go north", "look"])
    keys = {
        cache_key(r, **CONTEXT)
        for r in (
            base,
            request(["look", "go north"]),
            request(["go north", "look", "open chest"]),
            request(["go north"]),
        )
    }
    assert len(keys) == 4
    assert cache_key(request(["go north", "look"]), **CONTEXT) == cache_key(base, **CONTEXT)


def test_the_mock_takes_the_command_sharing_most_words_with_the_goal_first_on_ties() -> None:
    commands = ["look", "go north", "take the red ball", "open the red door"]
    assert overlap_rule("Open the red door", commands) == "open the red door"
    assert overlap_rule("Pick up the red ball", commands) == "take the red ball"
    assert overlap_rule("red", commands) == "take the red ball"  # tie: the earlier
    assert overlap_rule("", commands) == "look"
    assert SERVER.mock_rule(request(commands, "go north")) == "go north"


@pytest.mark.parametrize(
    "admissible",
    [[], ["look", "LOOK "], ["x" * 201], [f"go {i}" for i in range(MAX_COMMANDS + 1)]],
)
def test_a_state_without_a_clear_list_of_commands_is_refused(admissible: list[str]) -> None:
    with pytest.raises(ValidationError):
        request(admissible)


def test_the_mask_and_the_oracle_follow_the_admissible_commands() -> None:
    env = TRAINER.make_env(oracle=True)
    obs, info = env.reset(seed=3)
    seen = set()
    for _ in range(30):
        state = state_of({"wire": obs["wire"][None]}, 0)
        mask = info["action_mask"]
        assert mask.tolist() == [i < len(state["admissible"]) for i in range(MAX_COMMANDS)]
        assert np.array_equal(env.action_masks(), mask)  # type: ignore[attr-defined]
        expert = env.unwrapped.expert()  # type: ignore[attr-defined]
        assert state["admissible"][info["oracle_action"]] == expert
        seen.add(tuple(state["admissible"]))
        obs, _, terminated, truncated, info = env.step(info["oracle_action"])
        if terminated or truncated:
            assert info["is_success"] is True
            assert "oracle_action" not in info
            obs, info = env.reset()
    assert len(seen) >= 4  # the lists really changed from state to state


def test_an_env_registered_with_gymnasium_is_a_text_env_too() -> None:
    import gymnasium as gym

    gym.register("TestGarden-v0", entry_point="examples.own_env:Garden")
    try:
        env = TRAINER.make_env("TestGarden-v0", oracle=True)
        obs, info = env.reset(seed=0)
        assert state_of({"wire": obs["wire"][None]}, 0)["admissible"][0] == "wait"
        assert info["oracle_action"] is not None
    finally:
        gym.registry.pop("TestGarden-v0")


def test_a_masked_slot_is_a_wasted_turn() -> None:
    env = TRAINER.make_env()
    obs, info = env.reset(seed=0)
    after, reward, terminated, truncated, info = env.step(MAX_COMMANDS - 1)
    assert np.array_equal(after["wire"], obs["wire"])
    assert (reward, terminated, truncated, info["action_text"]) == (0.0, False, False, WASTED_TURN)


def test_the_history_sent_is_the_commands_typed() -> None:
    venv = DummyVecEnv([lambda: TRAINER.make_env(oracle=True)])
    venv.seed(0)
    wrapped = HintObservation(venv, OracleHints(TRAINER.actions), domain=TRAINER, history=4)
    obs = wrapped.reset()
    assert isinstance(obs, dict)
    command = state_of(obs, 0)["admissible"][int(np.argmax(obs["hint"][0]))]
    wrapped.step(np.argmax(obs["hint"], axis=1))
    assert wrapped.core.history(0) == (command,)
    venv.close()


@pytest.mark.slow
def test_a_short_training_run_with_mock_hints(tmp_path: Path) -> None:
    from rl_trainer.core.local_server import local_hint_server
    from rl_trainer.running.run import run_one
    from rl_trainer.train import TrainArgs

    args = TrainArgs(domain="text", frames=512, n_envs=2, out=tmp_path, progress=False, plot=False)
    args = replace(args, hints="llm", algo="ppo", torch_threads=1)
    args = replace(args, text_step_limit=12)  # type: ignore[call-arg]  # a domain option
    with local_hint_server(["--backend", "mock"]) as url:
        result = run_one(args, 0, url)
    summary = result.summary
    assert (summary["domain"], summary["env"], summary["frames"]) == (
        "text",
        "TextKeyDoor-v0",
        512,
    )
    assert summary["client"]["sources"].get("mock", 0) > 0
    assert summary["episodes"] > 0


@pytest.mark.slow
def test_the_own_env_example_trains_at_a_small_budget(tmp_path: Path) -> None:
    result = subprocess.run(
        [
            *(sys.executable, "examples/own_env.py", "--frames", "256", "--n-envs", "2"),
            *("--torch-threads", "1", "--out", str(tmp_path), "--no-progress", "--no-plot"),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    [path] = tmp_path.rglob("summary.json")
    summary = json.loads(path.read_text())
    assert (summary["domain"], summary["frames"]) == ("text", 256)
    assert summary["client"]["sources"].get("mock", 0) > 0
