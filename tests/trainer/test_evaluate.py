"""hint-eval: its baselines, intervals and seeds, and a whole evaluation against the mock."""

from __future__ import annotations

import csv
import json
from collections import Counter
from pathlib import Path
from typing import Any, cast

import httpx
import numpy as np
import pytest
import tyro
from fastapi.testclient import TestClient

from hint_server.app import create_app
from hint_server.settings import Settings
from rl_trainer.domains.minigrid.evaluate import (
    Answer,
    VariantResult,
    Visit,
    baselines,
    bot_visits,
    evaluate_and_write,
    summary_row,
)
from rl_trainer.evaluation.cli import EvalArgs
from rl_trainer.evaluation.core import ask, bootstrap_interval, wilson_interval

GOTO = "BabyAI-GoToObj-v0"


def visit(reference: str, step: int = 0) -> Visit:
    return Visit(GOTO, 0, step, {}, reference)


def answer(v: Visit, action: str | None) -> Answer:
    return Answer(v, action is not None, action, None if action else "timeout", 1.0, None)


def test_baselines_on_hand_made_visits() -> None:
    visits = [visit("forward", i) for i in range(3)] + [visit("left", 3)]
    # Three allowed answers in the first three states, the reference not allowed in the last.
    uniform_p = {v: 1 / 3 for v in visits[:3]} | {visits[3]: 0.0}
    base = baselines(visits, uniform_p)
    assert base.majority_action == "forward"
    assert base.majority == pytest.approx(0.75)
    assert base.uniform == pytest.approx(0.25)
    assert base.best == pytest.approx(0.75)
    assert base.best_name == "always forward"


def test_uniform_is_the_best_baseline_when_no_action_dominates() -> None:
    visits = [visit(a, i) for i, a in enumerate(["forward", "left", "right", "pickup"])]
    base = baselines(visits, dict.fromkeys(visits, 0.5))
    assert base.best == pytest.approx(0.5)
    assert base.best_name == "uniform"


def test_margin_is_over_the_best_baseline() -> None:
    visits = [visit("forward", i) for i in range(3)] + [visit("left", 3)]
    uniform_p = dict.fromkeys(visits, 1 / 7)
    hints = ["forward", "left", "left", None]  # agrees once; one unavailable
    result = VariantResult("tuples", "zero_shot", "instruction")
    result.answers = [answer(v, h) for v, h in zip(visits, hints, strict=True)]
    row = summary_row(result, "all", result.answers, uniform_p)
    assert row["agree_pct"] == 25.0
    assert row["valid_pct"] == 75.0
    assert row["majority_pct"] == 75.0
    assert row["margin_pct"] == -50.0
    assert row["margin_low_pct"] <= -50.0 <= row["margin_high_pct"]
    assert row["unavailable"] == "timeout 1"


@pytest.mark.parametrize(
    ("successes", "n", "expected"),
    # Reference values of the Wilson score interval at z = 1.96 (Newcombe 1998, Table I).
    [(81, 263, (0.2553, 0.3662)), (15, 148, (0.0624, 0.1605)), (0, 20, (0.0, 0.1611))],
)
def test_wilson_interval_on_known_counts(
    successes: int, n: int, expected: tuple[float, float]
) -> None:
    assert wilson_interval(successes, n) == pytest.approx(expected, abs=1e-4)


def test_bootstrap_interval_brackets_the_mean_and_collapses_on_constants() -> None:
    low, high = bootstrap_interval([1.0] * 30 + [0.0] * 70)
    assert low < 0.3 < high
    assert high - low < 0.25
    assert bootstrap_interval([0.5] * 10) == pytest.approx((0.5, 0.5))


def test_seeds_pick_the_given_env_seeds() -> None:
    args = tyro.cli(EvalArgs, args=["--seeds", "100", "103"])
    assert args.env_seeds() == (100, 103)
    assert tyro.cli(EvalArgs, args=["--episodes", "3"]).env_seeds() == (0, 1, 2)
    visits = bot_visits(GOTO, args.env_seeds(), max_states=3, history=2)
    assert {v.seed for v in visits} == {100, 103}
    first = bot_visits(GOTO, [103], max_states=1, history=2)[0]
    assert first.request == next(v for v in visits if v.seed == 103).request
    assert first.request != visits[0].request
    assert all(v.request["history"] == [] for v in bot_visits(GOTO, [103], 4, history=0))


def test_each_visits_history_is_the_bots_last_actions_up_to_the_asked_number() -> None:
    visits = bot_visits(GOTO, [100], max_states=8, history=4)
    played = [v.reference for v in visits]
    assert len(visits) > 5
    for v in visits:
        assert v.request["history"] == played[max(0, v.step - 4) : v.step]


def test_full_grid_visits_are_the_same_bot_states_shown_whole() -> None:
    view = bot_visits(GOTO, [5], max_states=4, history=2)
    full = bot_visits(GOTO, [5], max_states=4, history=2, observation="full")
    assert [v.reference for v in full] == [v.reference for v in view]
    assert [v.request["history"] for v in full] == [v.request["history"] for v in view]
    grid = np.asarray(full[0].request["state"]["image"])
    assert grid.shape[:2] != (7, 7)
    assert (grid[..., 0] == 10).sum() == 1  # one agent cell: the schema's full grid
    with TestClient(create_app(Settings(backend="mock"))) as client:
        response = client.post("/v1/hints", json={"requests": [v.request for v in full]})
    assert response.status_code == 200
    assert all(hint["available"] for hint in response.json()["hints"])


def rows(path: Path) -> list[dict[str, Any]]:
    with path.open() as f:
        return list(csv.DictReader(f))


def test_an_evaluation_against_the_mock_writes_tables_that_the_states_recompute(
    tmp_path: Path,
) -> None:
    args = tyro.cli(
        EvalArgs,
        args=[
            *("--envs", GOTO, "--seeds", "1", "2", "--max-states", "4"),
            *("--encodings", "tuples", "--promptings", "zero_shot"),
            *("--abstractions", "primitive", "subgoal", "--out", str(tmp_path)),
        ],
    )
    visits = bot_visits(GOTO, args.env_seeds(), args.max_states, args.history)
    with TestClient(create_app(Settings(backend="mock"))) as client:
        # The test client is an httpx.Client that calls the app in process.
        table = evaluate_and_write(cast(httpx.Client, client), args, visits)
    assert "always" in table
    assert "95% CI" in table
    states = rows(tmp_path / "hint_eval_states.csv")
    assert len(states) == 2 * len(visits)
    assert {s["seed"] for s in states} == {"1", "2"}
    summary = {(r["abstraction"], r["env"]): r for r in rows(tmp_path / "hint_eval.csv")}
    for abstraction in ("primitive", "subgoal"):
        mine = [s for s in states if s["abstraction"] == abstraction]
        row = summary[(abstraction, "all")]
        agree = 100 * sum(int(s["agree"]) for s in mine) / len(mine)
        uniform = 100 * sum(float(s["uniform_p"]) for s in mine) / len(mine)
        assert float(row["agree_pct"]) == pytest.approx(agree, abs=0.05)
        assert float(row["uniform_pct"]) == pytest.approx(uniform, abs=0.05)
        assert float(row["agree_low_pct"]) <= agree <= float(row["agree_high_pct"])
        # Minigrid's primitive answers are its 7 actions, in every state.
        assert {s["uniform_p"] for s in mine} <= {str(round(1 / 7, 6)), "0.0"}


def test_variants_are_checked_against_what_the_domain_supports() -> None:
    args = tyro.cli(EvalArgs, args=["--promptings", "few_shot", "--abstractions", "subgoal"])
    assert ("relative", "few_shot", "subgoal") in args.variants("minigrid")
    assert len(args.variants("minigrid")) == 4
    with pytest.raises(SystemExit, match="no encoding"):
        tyro.cli(EvalArgs, args=["--encodings", "asci"]).variants("minigrid")


def test_hints_that_timed_out_are_asked_for_again() -> None:
    # The server answers the first ask of each state late, the next one with the model's hint.
    asked: Counter[str] = Counter()

    def server(request: httpx.Request) -> httpx.Response:
        hints = []
        for r in json.loads(request.content)["requests"]:
            asked[r["goal"]] += 1
            if asked[r["goal"]] == 1:
                hints.append({"available": False, "reason": "timeout", "latency_ms": 100.0})
            else:
                hints.append({"available": True, "action_name": "left", "latency_ms": 5.0})
        return httpx.Response(200, json={"hints": hints})

    with httpx.Client(transport=httpx.MockTransport(server), base_url="http://x") as client:
        hints = ask(client, [{"goal": "a"}, {"goal": "b"}], retries=2)
        assert [h["available"] for h in hints] == [True, True]
        assert [h["latency_ms"] for h in hints] == [105.0, 105.0]
        assert ask(client, [{"goal": "c"}], retries=0)[0]["reason"] == "timeout"
    assert asked == {"a": 2, "b": 2, "c": 1}


def test_hint_eval_compares_the_view_and_the_full_grid_on_the_same_states(
    tmp_path: Path,
) -> None:
    args = tyro.cli(
        EvalArgs,
        args=[
            *("--envs", GOTO, "--seeds", "1", "--max-states", "3"),
            *("--encodings", "relative", "--promptings", "zero_shot"),
            *("--abstractions", "instruction", "--observation", "view", "full"),
            *("--out", str(tmp_path)),
        ],
    )
    visits = bot_visits(GOTO, args.env_seeds(), args.max_states, args.history)
    with TestClient(create_app(Settings(backend="mock"))) as client:
        table = evaluate_and_write(cast(httpx.Client, client), args, visits)
    assert "the 7×7 view or the full grid" in table
    paired = table.split("The same states in each observation, paired:", 1)[1]
    overall = next(line for line in paired.splitlines() if line.startswith("| all |"))
    cells = [c.strip() for c in overall.strip("|").split("|")]
    assert cells[2:4] == ["view → full", str(len(visits))]
    with (tmp_path / "hint_eval_states.csv").open() as f:
        states = list(csv.DictReader(f))
    by_view = {o: [s for s in states if s["observation"] == o] for o in ("view", "full")}
    assert len(by_view["view"]) == len(by_view["full"]) == len(visits)
    assert [s["reference"] for s in by_view["view"]] == [s["reference"] for s in by_view["full"]]
    # Seed 1 starts with the target (a yellow key) behind the agent: the mock's rule
    # explores on the view, and turns toward the key on the grid.
    assert by_view["view"][0]["hint"] == "forward"
    assert by_view["full"][0]["hint"] in ("left", "right")
    # The first state's target (a yellow key behind the agent) is out of the view.
    assert by_view["view"][0]["target_in_view"] == "0"
    hidden = sum(s["target_in_view"] == "0" for s in by_view["view"])
    row = f"| {GOTO}, target out of view | relative/zero_shot/instruction | view → full | "
    assert row + f"{hidden} |" in paired
