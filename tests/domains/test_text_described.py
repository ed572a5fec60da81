"""The text domain over an env that is not a text env (issue 29): a user's describer and
action list (``--text-describer``, ``--text-actions``), a user's oracle (``--text-oracle``),
and the one clear error each bad value gives before a run starts. The env is
``described_toy``'s corridor."""

from __future__ import annotations

import doctest
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

import rl_trainer.domains.text.hooks
from rl_trainer.cli import main
from rl_trainer.core.hint_sources import OracleHints
from rl_trainer.core.wrappers import HintObservation
from rl_trainer.domains import get_domain
from rl_trainer.domains.text import TextEnvOptions, state_of
from rl_trainer.running.run import run_one
from rl_trainer.train import train_args
from rl_trainer.usage import UsageError, check_train_args
from tests.domains import described_toy as toy

TRAINER = get_domain("text")
TOY = "tests.domains.described_toy"
ENV = f"{TOY}:make_env"


def options(
    text_describer: str | None = None,
    text_actions: str | None = None,
    text_oracle: str | None = None,
) -> TextEnvOptions:
    """The text options naming these attributes of ``described_toy``."""

    def toy_name(attribute: str | None) -> str | None:
        return None if attribute is None else f"{TOY}:{attribute}"

    return TextEnvOptions(
        text_describer=toy_name(text_describer),
        text_actions=toy_name(text_actions),
        text_oracle=toy_name(text_oracle),
    )


def observed(obs: dict[str, np.ndarray]) -> dict[str, Any]:
    return state_of({"wire": obs["wire"][None]}, 0)


def test_the_hooks_doctests() -> None:
    assert doctest.testmod(rl_trainer.domains.text.hooks).failed == 0


@pytest.mark.parametrize(
    ("actions", "plays"),
    [("COMMANDS", {"walk west": 0, "wait": 1, "walk east": 2}), ("BY_NAME", toy.BY_NAME)],
)
def test_each_slot_plays_the_env_action_its_command_names(
    actions: str, plays: dict[str, int]
) -> None:
    env = TRAINER.make_env(ENV, options=options(text_describer="describe", text_actions=actions))
    obs, info = env.reset(seed=0)
    state = observed(obs)
    assert state["observation"] == "You are in cell 0 of 4."
    assert state["admissible"] == list(plays)
    assert info["goal"] == toy.GOAL
    assert info["action_mask"].tolist()[:4] == [True, True, True, False]
    for slot, command in enumerate(state["admissible"]):
        _, _, _, _, info = env.step(slot)
        assert env.unwrapped.played[-1] == plays[command]  # type: ignore[attr-defined]
        assert info["action_text"] == command


def test_an_action_function_gives_each_states_commands_and_the_reward_gives_success() -> None:
    env = TRAINER.make_env(
        ENV, oracle=True, options=options(text_describer="describe_only", text_actions="moves")
    )
    obs, info = env.reset(seed=0)
    assert observed(obs) == {"observation": "Cell 0.", "admissible": ["walk east", "wait"]}
    assert int(info["action_mask"].sum()) == 2
    # The env's own expert action (east), named by its command.
    assert info["oracle_action"] == 0
    obs, _, _, _, info = env.step(0)
    assert observed(obs)["admissible"] == ["walk east", "wait", "walk west"]
    assert int(info["action_mask"].sum()) == 3
    for _ in range(toy.LENGTH - 2):
        obs, reward, terminated, truncated, info = env.step(0)
    assert (reward, terminated, truncated, info["is_success"]) == (1.0, True, False, True)
    assert "oracle_action" not in info


def test_a_run_cut_short_is_no_success() -> None:
    env = TRAINER.make_env(
        ENV,
        options=replace(
            options(text_describer="describe", text_actions="COMMANDS"), text_step_limit=2
        ),
    )
    env.reset(seed=0)
    env.step(1)
    *_, terminated, truncated, info = env.step(1)
    assert (terminated, truncated, info["is_success"]) == (False, True, False)


def test_the_users_oracle_replaces_the_envs_and_sees_the_state() -> None:
    toy.ORACLE_CALLS.clear()
    chosen = options(text_describer="describe", text_actions="moves", text_oracle="stand_still")
    env = TRAINER.make_env(ENV, oracle=True, options=chosen)
    obs, info = env.reset(seed=0)
    assert observed(obs)["admissible"][info["oracle_action"]] == "wait"
    assert toy.ORACLE_CALLS == [("You are in cell 0 of 4.", ("walk east", "wait"), toy.GOAL)]
    silent = TRAINER.make_env(
        ENV, oracle=True, options=replace(chosen, text_oracle=f"{TOY}:no_hint")
    )
    assert silent.reset(seed=0)[1]["oracle_action"] is None


def test_the_users_oracle_replaces_a_text_envs_own() -> None:
    env = TRAINER.make_env(oracle=True, options=options(text_oracle="look_around"))
    obs, info = env.reset(seed=0)
    assert env.unwrapped.expert() != "look"  # type: ignore[attr-defined]
    assert observed(obs)["admissible"][info["oracle_action"]] == "look"


def test_oracle_hints_show_the_users_oracles_command() -> None:
    chosen = options(text_describer="describe", text_actions="COMMANDS", text_oracle="stand_still")
    venv = DummyVecEnv([lambda: TRAINER.make_env(ENV, oracle=True, options=chosen)])
    venv.seed(0)
    hinted = HintObservation(venv, OracleHints(TRAINER.actions), domain=TRAINER)
    obs = hinted.reset()
    assert isinstance(obs, dict)
    assert state_of(obs, 0)["admissible"][int(np.argmax(obs["hint"][0]))] == "wait"
    assert obs["hint"][0].sum() == 1
    venv.close()


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        (
            {"text_describer": "tests.domains.nope:describe"},
            "--text-describer 'tests.domains.nope:describe': no module named 'tests.domains.nope'",
        ),
        (
            {"text_describer": f"{TOY}:nothing"},
            f"--text-describer '{TOY}:nothing': module '{TOY}' has no attribute 'nothing'",
        ),
        ({"text_describer": "describe"}, "--text-describer 'describe' is not module:attribute"),
        (
            {"text_actions": f"{TOY}:TOO_MANY"},
            f"--text-actions '{TOY}:TOO_MANY': 'jump' plays 3, which is not one of the env's "
            "actions (Discrete(3))",
        ),
        (
            {"text_actions": f"{TOY}:bad_moves"},
            f"--text-actions '{TOY}:bad_moves': 'fly' plays 7, which is not one of the env's",
        ),
        (
            {"text_oracle": f"{TOY}:NOT_A_FUNCTION"},
            f"--text-oracle '{TOY}:NOT_A_FUNCTION' is not a function (it is of type int)",
        ),
        ({"env": f"{TOY}:make_it"}, f"--env '{TOY}:make_it': module '{TOY}' has no attribute"),
        ({"text_actions": None}, "info must carry 'admissible_commands'"),
        (
            {"env": "minigrid:MiniGrid-Nowhere-v0"},
            "--env 'minigrid:MiniGrid-Nowhere-v0': importing minigrid registers no env",
        ),
    ],
)
def test_a_bad_hook_is_refused_before_a_run(settings: dict[str, Any], message: str) -> None:
    good: dict[str, Any] = {
        "env": ENV,
        "text_describer": f"{TOY}:describe",
        "text_actions": f"{TOY}:COMMANDS",
    }
    check_train_args(train_args(domain="text", **good))
    with pytest.raises(UsageError) as refused:
        check_train_args(train_args(domain="text", **(good | settings)))
    assert message in str(refused.value)


def test_the_command_line_says_it_in_one_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    monkeypatch.chdir(tmp_path)
    argv = ["train", "--domain", "text", "--env", ENV, "--text-actions", f"{TOY}:TOO_MANY"]
    monkeypatch.setattr(sys, "argv", ["rl-trainer", *argv, "--text-describer", f"{TOY}:describe"])
    with pytest.raises(SystemExit) as exit_:
        main()
    assert exit_.value.code == 2
    [line] = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("rl-trainer: error: --text-actions")
    assert "'jump' plays 3" in line
    assert not list(tmp_path.iterdir())  # nothing started


def test_an_env_registered_with_gymnasium_keeps_its_own_wrappers() -> None:
    gym.register("TestCorridor-v0", entry_point=f"{TOY}:Corridor", max_episode_steps=2)
    try:
        args = train_args(
            domain="text",
            env="TestCorridor-v0",
            text_describer=f"{TOY}:describe",
            text_actions=f"{TOY}:COMMANDS",
        )
        check_train_args(args)  # --domain text takes any registered id
        env = TRAINER.make_env(
            "TestCorridor-v0", options=options(text_describer="describe", text_actions="COMMANDS")
        )
        env.reset(seed=0)
        env.step(1)
        *_, truncated, info = env.step(1)
        assert (truncated, info["is_success"]) == (True, False)  # its TimeLimit
    finally:
        gym.registry.pop("TestCorridor-v0")


def test_a_minigrid_env_named_by_its_module_plays_through_a_describer() -> None:
    settings: dict[str, Any] = {
        "env": "minigrid:MiniGrid-Empty-5x5-v0",
        "text_describer": f"{TOY}:describe_minigrid",
        "text_actions": f"{TOY}:MINIGRID_ACTIONS",
    }
    args = train_args(domain="text", **settings)
    check_train_args(args)
    env = TRAINER.make_env(settings["env"], options=TRAINER.options_from(args))
    obs, info = env.reset(seed=0)
    assert observed(obs) == {
        "observation": "You face direction 0.",
        "admissible": toy.MINIGRID_ACTIONS,
    }
    assert info["goal"] == "get to the green goal square"
    slots = [toy.MINIGRID_ACTIONS.index(c) for c in ["go forward", "go forward", "turn right"]]
    for slot in [*slots, slots[0]]:
        *_, terminated, _, info = env.step(slot)
        assert not terminated
    _, reward, terminated, _, info = env.step(slots[0])
    assert float(reward) > 0
    assert terminated
    assert info["is_success"]  # from the reward: Minigrid's info does not say


@pytest.mark.slow
def test_a_short_run_with_the_users_oracle(tmp_path: Path) -> None:
    args = train_args(
        domain="text",
        env=ENV,
        text_describer=f"{TOY}:describe",
        text_actions=f"{TOY}:moves",
        text_oracle=f"{TOY}:stand_still",
        text_step_limit=8,
        hints="oracle",
        algo="ppo",
        frames=128,
        n_envs=1,
        out=tmp_path,
        progress=False,
        plot=False,
        torch_threads=1,
    )
    summary = run_one(args, 0, None).summary
    assert (summary["domain"], summary["env"], summary["frames"]) == ("text", ENV, 128)
    assert summary["hint_available"] == pytest.approx(1.0)
    config = json.loads((next(tmp_path.rglob("config.json"))).read_text())
    assert config["text_oracle"] == f"{TOY}:stand_still"
