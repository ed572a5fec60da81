"""TextWorld games through the text domain (issue 29): ``text-games`` makes a seeded game
offline, the env offers its admissible commands as masked slots, the walkthrough's next
command is the oracle and following it wins, and a short MaskablePPO run with oracle hints
trains on it. Skipped without the ``textworld`` extra."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import orjson
import pytest
from pydantic import TypeAdapter

from hintrl_schemas import HintRequest
from rl_trainer.domains import domain_for_env, get_domain
from rl_trainer.domains.base import wire_request
from rl_trainer.domains.text import state_of
from rl_trainer.domains.text.games import GamesArgs, make_games

pytest.importorskip(
    "textworld", reason="TextWorld is the optional extra: pip install -e '.[textworld]'"
)
pytestmark = pytest.mark.slow

REQUESTS: TypeAdapter[Any] = TypeAdapter(HintRequest)
DOMAIN = get_domain("text")


@pytest.fixture(scope="module")
def games(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("games")
    made = make_games(GamesArgs(out=out, count=1, seed=1234))
    assert [g.name for g in made] == ["game-1234.z8"]
    return out


def test_following_the_walkthrough_wins_with_the_mask_on_its_commands(games: Path) -> None:
    env_id = f"textworld:{games}"
    assert domain_for_env(env_id) is DOMAIN
    env = DOMAIN.make_env(env_id, oracle=True)
    obs, info = env.reset(seed=0)
    assert "objective" not in info
    assert info["goal"]
    for _ in range(20):
        state = state_of({"wire": obs["wire"][None]}, 0)
        body = wire_request("text", state, info["goal"], history=["look"])
        assert REQUESTS.validate_json(orjson.dumps(body)).domain == "text"
        assert info["action_mask"].sum() == len(state["admissible"]) > 1
        assert info["action_mask"][info["oracle_action"]]
        obs, reward, terminated, truncated, info = env.step(info["oracle_action"])
        if terminated or truncated:
            break
    assert (terminated, reward, info["is_success"]) == (True, 1.0, True)
    env.close()


def test_a_short_maskable_ppo_run_with_oracle_hints(games: Path, tmp_path: Path) -> None:
    from rl_trainer.running.run import run_one
    from rl_trainer.train import TrainArgs

    args = TrainArgs(domain="text", frames=256, n_envs=2, out=tmp_path, progress=False, plot=False)
    args = replace(args, env=f"textworld:{games}", hints="oracle", algo="ppo", torch_threads=1)
    summary = run_one(args, 0, None).summary
    assert (summary["domain"], summary["frames"]) == ("text", 256)
    assert summary["hint_available"] == pytest.approx(1.0)
    assert summary["episodes"] > 0
    episodes = (Path(summary["run"]) / "episodes.csv").read_text().splitlines()
    assert len(episodes) > 1
    assert json.loads((Path(summary["run"]) / "config.json").read_text())["text_step_limit"]
