"""The thesis's settings as options: the full grid (wire, prompts, rule), the hint embedding,
torch-ac's PPO settings and the 1,000-episode window."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pydantic import ValidationError

from hint_server.domains.minigrid import DOMAIN as SERVER_DOMAIN
from hintrl_schemas.domains.minigrid import (
    MAX_GRID,
    MinigridHintRequest,
    MinigridState,
    agent_cell,
    egocentric,
    is_full_grid,
)
from rl_trainer.algos.models import build_model
from rl_trainer.domains.base import EnvSettings
from rl_trainer.domains.minigrid import AVAILABLE_DIM, HINT_DIM, MinigridOptions, env_factory
from rl_trainer.running.parts import make_vec_env
from rl_trainer.running.runlog import Episode, summarize
from rl_trainer.train import TrainArgs, train_args

WALL, EMPTY, AGENT, BALL = (2, 5, 0), (1, 0, 0), 10, 6


def full_env(env_id: str = "BabyAI-GoToObj-v0") -> Any:
    options = MinigridOptions(observation="full")
    return env_factory(EnvSettings(env_id, options=options))


def grid(width: int, height: int, agent: tuple[int, int], direction: int) -> list[list[Any]]:
    """A walled room with the agent at ``agent``."""
    image = [
        [
            list(WALL if x in (0, width - 1) or y in (0, height - 1) else EMPTY)
            for y in range(height)
        ]
        for x in range(width)
    ]
    image[agent[0]][agent[1]] = [AGENT, 0, direction]
    return image


def request(
    image: list[list[Any]], direction: int, goal: str, **options: str
) -> MinigridHintRequest:
    return MinigridHintRequest.model_validate(
        {
            "domain": "minigrid",
            "state": {"image": image, "direction": direction},
            "goal": goal,
            "options": {"abstraction": "primitive", **options},  # not the shipped default
        }
    )


# The wire -----------------------------------------------------------------------------------


@pytest.mark.parametrize("env_id", ["BabyAI-GoToObj-v0", "BabyAI-OpenDoor-v0"])
def test_a_full_grid_from_minigrid_validates_and_places_the_agent(env_id: str) -> None:
    env = full_env(env_id)
    obs, _ = env.reset(seed=3)
    state = MinigridState.model_validate(
        {"image": obs["image"].tolist(), "direction": int(obs["direction"])}
    )
    assert is_full_grid(state)
    assert agent_cell(state) == tuple(env.unwrapped.agent_pos)
    assert len(state.image) == env.unwrapped.width  # 8 for GoToObj, 22 for OpenDoor


def test_rectangular_grids_up_to_the_largest_are_accepted() -> None:
    state = MinigridState.model_validate({"image": grid(MAX_GRID, 9, (4, 4), 1), "direction": 1})
    assert agent_cell(state) == (4, 4)
    with pytest.raises(ValidationError, match="at most 25"):
        MinigridState.model_validate({"image": grid(MAX_GRID + 1, 9, (4, 4), 1), "direction": 1})


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda g: g[2][2].__init__([AGENT, 0, 0]), "one agent cell, got 2"),
        (lambda g: g[3].pop(), "column 3 has 6 cells, expected 7"),
        (lambda g: g[1][1].__setitem__(2, 3), r"cell \(1, 1\) has state 3"),
    ],
)
def test_bad_full_grids_are_refused_naming_the_fault(change: Any, message: str) -> None:
    image = grid(9, 7, (4, 4), 0)
    change(image)
    with pytest.raises(ValidationError, match=message):
        MinigridState.model_validate({"image": image, "direction": 0})


def test_the_agent_cell_must_face_the_direction() -> None:
    with pytest.raises(ValidationError, match="faces 0, direction is 2"):
        MinigridState.model_validate({"image": grid(7, 7, (3, 3), 0), "direction": 2})


def test_a_view_without_an_agent_cell_stays_square_odd_and_small() -> None:
    square = [[list(EMPTY)] * 17 for _ in range(17)]
    with pytest.raises(ValidationError, match="at most 15 columns"):
        MinigridState.model_validate({"image": square, "direction": 0})


def test_turning_a_full_grid_gives_minigrids_own_view_where_it_sees() -> None:
    env = full_env("BabyAI-OpenDoor-v0")
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=1)
    for _ in range(30):
        u = env.unwrapped
        state = MinigridState.model_validate(
            {"image": obs["image"].tolist(), "direction": int(obs["direction"])}
        )
        turned = egocentric(state)
        ax, ay = agent_cell(turned)
        front = u.front_pos
        assert turned.image[ax][ay - 1] == state.image[front[0]][front[1]]
        view = u.gen_obs()["image"]
        size = view.shape[0]
        for x in range(size):
            for y in range(size - 1):  # the view's bottom row holds the agent's own cell
                gx, gy = ax - size // 2 + x, ay - (size - 1) + y
                inside = 0 <= gx < len(turned.image) and 0 <= gy < len(turned.image[0])
                if inside and view[x][y][0] != 0:  # 0: occluded in the view
                    assert list(view[x][y]) == list(turned.image[gx][gy])
        obs, *_ = env.step(int(rng.integers(3)))


# Prompts and the rule -----------------------------------------------------------------------


def test_the_ascii_prompt_draws_the_whole_grid_with_the_agent_pointing_its_way() -> None:
    image = grid(9, 6, (2, 3), 0)
    image[6][3] = [BALL, 0, 0]  # a red ball 4 cells east of the agent
    r = request(image, 0, "go to the red ball", encoding="ascii")
    rows = SERVER_DOMAIN.encode(r).splitlines()
    assert len(rows) == 6 + 1  # every row, and the footer
    assert rows[3].split() == ["##", "..", ">>", "..", "..", "..", "Br", "..", "##"]
    assert "You face east" in rows[-1]
    assert "'>>'" in (SERVER_DOMAIN.legend(r) or "")
    assert "whole grid" in SERVER_DOMAIN.task(r)


def test_other_encodings_and_the_rule_read_the_grid_from_the_agents_side() -> None:
    image = grid(9, 9, (4, 4), 3)  # facing north
    image[4][2] = [BALL, 0, 0]  # two ahead
    image[4][7] = [BALL, 1, 0]  # a green ball three behind
    ahead = request(image, 3, "go to the red ball", encoding="relative")
    assert "Red ball: 2 ahead" in SERVER_DOMAIN.encode(ahead)
    assert "Green ball: 3 behind" in SERVER_DOMAIN.encode(ahead)
    assert SERVER_DOMAIN.mock_rule(ahead) == "forward"
    behind = request(image, 3, "go to the green ball")
    assert SERVER_DOMAIN.mock_rule(behind) in ("left", "right")  # turn round, not walk away
    subgoal = request(image, 3, "go to the green ball", abstraction="subgoal")
    assert "GoTo(green ball)" in SERVER_DOMAIN.candidates(subgoal)


# The trainer --------------------------------------------------------------------------------


def test_the_full_observation_reaches_the_agent_with_its_agent_cell() -> None:
    venv = make_vec_env(train_args(observation="full", n_envs=2), 0, oracle=False)
    obs = venv.reset()
    assert obs["image"].shape == (2, 8, 8, 3)
    assert ((obs["image"][..., 0] == AGENT).sum(axis=(1, 2)) == 1).all()
    venv.close()


def model_and_obs(args: TrainArgs, tmp_path: Path) -> tuple[Any, dict[str, Any]]:
    """A model on hinted envs, and its first observation as the policy's tensors."""
    from stable_baselines3.common.vec_env import VecMonitor

    from rl_trainer.core.hint_sources import OracleHints
    from rl_trainer.core.wrappers import HintObservation
    from rl_trainer.resolution import domain_of

    venv = HintObservation(
        make_vec_env(args, 0, oracle=True),
        OracleHints(domain_of(args).actions),
        domain=domain_of(args),
    )
    model = build_model(args, VecMonitor(venv), 0, tmp_path)
    obs, _ = model.policy.obs_to_tensor(model.env.reset())
    model.env.close()
    return model, obs


def test_the_hint_embedding_adds_48_features_zeroed_without_a_hint(tmp_path: Path) -> None:
    import torch

    args = TrainArgs(hints="oracle", n_envs=2, torch_threads=1)
    flat, _ = model_and_obs(args, tmp_path)
    model, obs = model_and_obs(replace(args, hint_input="embedding"), tmp_path)
    policy = model.policy
    width = HINT_DIM + AVAILABLE_DIM
    # the one-hot (7) and the bit (1) give way to the two embeddings
    assert policy.features_extractor.features_dim - flat.policy.features_extractor.features_dim == (
        width - 8
    )
    with torch.no_grad():
        shown = policy.extract_features(obs, policy.features_extractor)[:, -width:]
        assert bool(obs["hint_available"].all())
        assert shown.abs().sum() > 0
        obs["hint_available"] = torch.zeros_like(obs["hint_available"])
        hidden = policy.extract_features(obs, policy.features_extractor)[:, -width:]
    assert torch.equal(hidden, torch.zeros_like(hidden))


def test_torch_acs_ppo_settings_reach_the_algorithm(tmp_path: Path) -> None:
    args = TrainArgs(n_envs=2, ppo_steps=256, learning_rate=5e-4, ent_coef=0.015)
    venv = make_vec_env(args, 0, oracle=False)
    from stable_baselines3.common.vec_env import VecMonitor

    model = build_model(args, VecMonitor(venv), 0, tmp_path)
    venv.close()
    assert (model.n_steps, model.ent_coef, model.learning_rate) == (256, 0.015, 5e-4)
    assert (model.batch_size, model.n_epochs, model.gae_lambda) == (256, 4, 0.95)


def test_the_thesis_window_counts_thresholds_only_after_1000_episodes() -> None:
    # 500 failures, then successes: over 100 episodes 90% comes at episode 590
    episodes = [
        Episode((i + 1) * 10, float(i >= 500), 5, i >= 500, None, None) for i in range(1_999)
    ]
    assert summarize(episodes, 1_000)["frames_to_success"]["90"] == 14_000
    assert summarize(episodes, 100)["frames_to_success"]["90"] == 5_900
    short = episodes[:999]  # the 1,000-episode window is never full
    assert summarize(short, 1_000)["frames_to_success"]["90"] is None
    assert summarize(short, 1_000)["reached_by_first_window"] == []
