"""The generic text domain on BabyAI (issue 29): the BabyAI-Text-style describer, the commands
that name Minigrid's actions, the bot as the oracle, and ``hint-eval --domain text`` on the
very states that ``hint-eval --domain minigrid`` asks about."""

from __future__ import annotations

import csv
import doctest
from pathlib import Path
from typing import Any, cast

import httpx
import numpy as np
import pytest
import tyro
from fastapi.testclient import TestClient

import rl_trainer.domains.text.babyai
from hint_server.app import create_app
from hint_server.settings import Settings
from hintrl_schemas.domains.minigrid import ACTIONS
from rl_trainer.domains import get_domain
from rl_trainer.domains.minigrid.evaluate import bot_visits
from rl_trainer.domains.text import TextEnvOptions, state_of
from rl_trainer.domains.text.babyai import COMMANDS, describe, empty_view, view_sentences
from rl_trainer.domains.text.evaluate import oracle_states, run_text
from rl_trainer.evaluation.cli import EvalArgs

BABYAI = "rl_trainer.domains.text.babyai"
GO_TO_OBJ = f"{BABYAI}:go_to_obj"
OPTIONS = TextEnvOptions(text_describer=f"{BABYAI}:describe", text_actions=f"{BABYAI}:COMMANDS")
SEEDS = (100, 101)


def test_the_modules_doctests() -> None:
    assert doctest.testmod(rl_trainer.domains.text.babyai).failed == 0


def view_with(*cells: tuple[int, int, tuple[int, int, int]]) -> list[list[tuple[int, int, int]]]:
    view = empty_view()
    for x, y, cell in cells:
        view[x][y] = cell
    return view


def test_the_view_in_sentences() -> None:
    view = view_with(
        (3, 6, (5, 2, 0)),  # carried: a blue key
        (3, 4, (4, 4, 0)),  # an open yellow door 2 steps forward: it hides the wall past it
        (3, 1, (2, 5, 0)),
        (6, 6, (2, 5, 0)),  # a wall 3 steps right
        (1, 0, (9, 0, 0)),  # lava
        (0, 5, (0, 0, 0)),  # unseen
    )
    assert view_sentences(view) == [
        "You carry a blue key",
        "You see a wall 3 steps right",
        "You see an open yellow door 2 steps forward",
        "You see lava 2 steps left and 6 steps forward",
    ]
    # Out of sight, a wall is not seen: the line to it stops at the first unseen cell.
    hidden = view_with((2, 6, (0, 0, 0)), (0, 6, (2, 5, 0)))
    assert view_sentences(hidden) == ["You see nothing but floor"]
    assert view_sentences(view_with((2, 6, (2, 5, 0)))) == ["You see a wall 1 step left"]


def test_a_full_grid_is_refused() -> None:
    full = np.zeros((9, 9, 3), dtype=np.int64)
    full[4, 4] = (10, 0, 0)
    with pytest.raises(ValueError, match="full grid"):
        view_sentences(full)


def test_the_commands_name_minigrids_actions_in_its_order() -> None:
    from minigrid.core.actions import Actions

    names = {"left": "turn left", "right": "turn right", "forward": "go forward"}
    names |= {"pickup": "pick up"}
    assert [names.get(a.name, a.name) for a in Actions] == COMMANDS
    assert [a.name for a in Actions] == list(ACTIONS)


def test_each_slot_plays_its_action_and_the_oracle_is_the_bots() -> None:
    env = get_domain("text").make_env(GO_TO_OBJ, oracle=True, options=OPTIONS)
    bot = get_domain("minigrid").make_env("BabyAI-GoToObj-v0", oracle=True)
    obs, info = env.reset(seed=100)
    raw, raw_info = bot.reset(seed=100)
    state = state_of({"wire": obs["wire"][None]}, 0)
    assert state["admissible"] == COMMANDS
    assert info["goal"] == raw_info["mission"] == "go to the purple key"
    assert state["observation"] == describe(raw, raw_info)[0]
    assert info["oracle_action"] == raw_info["oracle_action"] is not None
    # Off the bot's path too: the text env's slot and the env's action are one move.
    for action in (1, 2, 2, 0):
        obs, _, _, _, info = env.step(action)
        raw, _, _, _, raw_info = bot.step(action)
        assert state_of({"wire": obs["wire"][None]}, 0)["observation"] == describe(raw, {})[0]
        assert info["oracle_action"] == raw_info["oracle_action"]


def test_hint_eval_asks_the_text_domain_about_the_minigrid_evaluators_states() -> None:
    text = oracle_states((GO_TO_OBJ,), SEEDS, 8, 4, OPTIONS)
    grid = bot_visits("BabyAI-GoToObj-v0", SEEDS, 8, 4)
    assert len(text) == len(grid) > 8
    for said, seen in zip(text, grid, strict=True):
        assert (said.seed, said.step, said.goal) == (seen.seed, seen.step, seen.request["goal"])
        assert said.state["admissible"][said.oracle] == COMMANDS[ACTIONS.index(seen.reference)]
        image = {"image": seen.request["state"]["image"]}
        assert said.state["observation"] == describe(image, {"mission": ""})[0]
        names = [COMMANDS[ACTIONS.index(a)] for a in seen.request["history"]]
        assert list(said.history) == names


def rows(path: Path) -> list[dict[str, Any]]:
    with path.open() as f:
        return list(csv.DictReader(f))


def test_hint_eval_on_the_text_domain_takes_the_describer_and_the_actions(
    tmp_path: Path,
) -> None:
    args = tyro.cli(
        EvalArgs,
        args=[
            *("--domain", "text", "--envs", GO_TO_OBJ, "--seeds", *map(str, SEEDS)),
            *("--text-describer", f"{BABYAI}:describe", "--text-actions", f"{BABYAI}:COMMANDS"),
            *("--promptings", "zero_shot", "--out", str(tmp_path)),
        ],
    )
    with TestClient(create_app(Settings(backend="mock"))) as client:
        table = run_text(cast(httpx.Client, client), args)
    assert f"--text-describer {BABYAI}:describe" in table
    hints = rows(tmp_path / "text_hints.csv")
    grid = bot_visits("BabyAI-GoToObj-v0", SEEDS, 8, 4)
    assert [h["oracle"] for h in hints] == [COMMANDS[ACTIONS.index(v.reference)] for v in grid]
    by_variant = {r["variant"]: r for r in rows(tmp_path / "text_eval.csv")}
    # The mock backend answers the mock's rule: its row and the yardstick's agree.
    served, rule = by_variant["plain/zero_shot/command"], by_variant["mock rule (goal words)"]
    assert served["agreement_pct"] == rule["agreement_pct"]
    assert float(by_variant["uniform over admissible"]["agreement_pct"]) == pytest.approx(
        100 / 7, abs=0.1
    )


def test_a_bad_describer_is_one_line_of_error(tmp_path: Path) -> None:
    args = tyro.cli(
        EvalArgs,
        args=[
            *("--domain", "text", "--envs", GO_TO_OBJ, "--out", str(tmp_path)),
            *("--text-describer", f"{BABYAI}:describes", "--text-actions", f"{BABYAI}:COMMANDS"),
        ],
    )
    with pytest.raises(SystemExit, match=r"^hint-eval: --text-describer .* no attribute"):
        run_text(cast(httpx.Client, None), args)
