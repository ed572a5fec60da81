"""hint-eval for Deal-or-No-Deal: the trivial baselines' expectations and the agreement of a
server's hints with the dataset's expert."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any, cast

import httpx
import pytest
import tyro
from fastapi.testclient import TestClient

from hint_server.app import create_app
from hint_server.settings import Settings
from hintrl_schemas.domains.dond import ACTIONS, Act, action_index
from rl_trainer.domains.dond.dataset import DatasetArgs, agreement, build
from rl_trainer.domains.dond.evaluate import (
    Scores,
    constant_act,
    run_dond,
    summary,
    uniform_act,
    uniform_action,
)
from rl_trainer.evaluation.cli import EvalArgs

# The partner offered one of each; no offer of mine yet: 2·3·4 = 24 proposals within the
# counts, then AGREE, DISAGREE and END (27 legal actions, 4 legal act types).
STATE = {
    "counts": [1, 2, 3],
    "my_values": [4, 0, 2],
    "partner_last_act": "PROPOSE",
    "partner_offer": [1, 1, 1],
    "my_last_offer": None,
    "turns_remaining": 9,
}


def context(act: Act, allocation: tuple[int, int, int] | None = None) -> dict[str, Any]:
    action = action_index(act, allocation)
    expert = {"act_type": act.value, "action": action, "action_name": ACTIONS[action]}
    return {"id": 0, "state": STATE, "expert": expert}


def test_uniform_legal_action_is_the_exact_expectation() -> None:
    assert uniform_action(context(Act.AGREE)) == pytest.approx(
        {"valid": 1.0, "act": 1 / 27, "exact": 1 / 27}
    )
    assert uniform_action(context(Act.PROPOSE, (1, 0, 2))) == pytest.approx(
        {"valid": 1.0, "act": 24 / 27, "exact": 1 / 27}
    )


def test_uniform_legal_act_then_allocation_is_the_exact_expectation() -> None:
    assert uniform_act(context(Act.AGREE)) == pytest.approx(
        {"valid": 1.0, "act": 1 / 4, "exact": 1 / 4}
    )
    assert uniform_act(context(Act.PROPOSE, (1, 0, 2))) == pytest.approx(
        {"valid": 1.0, "act": 1 / 4, "exact": 1 / 4 / 24}
    )


def test_a_constant_act_is_invalid_where_it_is_illegal() -> None:
    # No offer of mine is on the table, so INSIST is illegal here.
    assert constant_act(Act.INSIST)(context(Act.AGREE)) == {
        "valid": 0.0,
        "act": 0.0,
        "exact": 0.0,
    }
    assert constant_act(Act.PROPOSE)(context(Act.PROPOSE, (1, 0, 2))) == pytest.approx(
        {"valid": 1.0, "act": 1.0, "exact": 1 / 24}
    )


def test_scores_sum_per_expert_act_with_wilson_intervals() -> None:
    scores = Scores("v")
    agree, propose = context(Act.AGREE), context(Act.PROPOSE, (1, 0, 2))
    scores.add(agree, agreement(agree, action_index(Act.AGREE)))
    scores.add(propose, agreement(propose, action_index(Act.PROPOSE, (1, 0, 1))))
    scores.add(propose, agreement(propose, None))
    rows = {r["expert_act"]: r for r in summary(scores)}
    assert rows["all"]["contexts"] == 3
    assert rows["all"]["valid_pct"] == pytest.approx(66.7)
    assert rows["all"]["act_pct"] == pytest.approx(66.7)
    assert rows["all"]["exact_pct"] == pytest.approx(33.3)
    assert rows["PROPOSE"]["act_pct"] == 50.0
    assert rows["PROPOSE"]["exact_pct"] == 0.0
    assert rows["AGREE"]["exact_pct"] == 100.0
    assert rows["AGREE"]["exact_ci"] == "21–100"  # Wilson, 1 of 1


def evaluate(tmp_path: Path, settings: Settings, *extra: str) -> list[dict[str, str]]:
    args = tyro.cli(
        EvalArgs,
        args=[
            *("--domain", "dond", "--out", str(tmp_path), "--promptings", "zero_shot"),
            *extra,
        ],
    )
    with TestClient(create_app(settings)) as client:
        table = run_dond(cast(httpx.Client, client), args)
    assert "baseline: uniform legal action" in table
    return csv_rows(tmp_path / "dond_eval.csv")


def test_the_mock_on_the_dataset_scores_as_its_answers_say(tmp_path: Path) -> None:
    rows = evaluate(tmp_path, Settings(backend="mock"), "--encodings", "fields", "natural")
    overall = {r["variant"]: r for r in rows if r["expert_act"] == "all"}
    for name in ("fields/zero_shot/json", "natural/zero_shot/json"):
        mock = overall[name]
        assert mock["contexts"] == "100"
        assert mock["valid_pct"] == "100.0"
        # The partner-blind rule agrees on the act more often than always PROPOSE (60%).
        assert float(mock["act_pct"]) > float(overall["baseline: always PROPOSE"]["act_pct"])
    per_context = csv_rows(tmp_path / "dond_eval_contexts.csv")
    assert len(per_context) == 200
    contexts = {c["id"]: c for c in build(DatasetArgs())}
    for row in per_context:
        expected = agreement(contexts[int(row["id"])], ACTIONS.index(row["hint"]))
        assert {k: bool(int(row[k])) for k in ("valid", "act", "exact")} == expected
    fields = [r for r in per_context if r["variant"] == "fields/zero_shot/json"]
    share = sum(int(r["act"]) for r in fields) / len(fields)
    assert float(overall["fields/zero_shot/json"]["act_pct"]) == pytest.approx(100 * share)


def test_malformed_answers_are_invalid_and_agree_with_nothing(tmp_path: Path) -> None:
    dataset = tmp_path / "dond.jsonl"
    small = build(DatasetArgs(size=20, quotas=(("PROPOSE", 12), ("AGREE", 6), ("INSIST", 2))))
    dataset.write_text("".join(json.dumps(c) + "\n" for c in small))
    settings = Settings(backend="mock", mock_malformed_rate=0.4, mock_seed=3)
    rows = evaluate(tmp_path, settings, "--encodings", "fields", "--dond-dataset", str(dataset))
    per_context = csv_rows(tmp_path / "dond_eval_contexts.csv")
    assert len(per_context) == 20
    invalid = [r for r in per_context if r["hint"] == ""]
    assert invalid
    assert {r["reason"] for r in invalid} == {"invalid_output"}
    assert all(r["act"] == r["exact"] == "0" for r in invalid)
    [row] = [
        r for r in rows if r["variant"] == "fields/zero_shot/json" and r["expert_act"] == "all"
    ]
    assert float(row["valid_pct"]) == pytest.approx(100 * (20 - len(invalid)) / 20)
    assert f"invalid_output {len(invalid)}" in row["unavailable"]


def csv_rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))
