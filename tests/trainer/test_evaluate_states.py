"""``hint-eval --states``: hints scored on saved states against their oracle action, by
level and stage, beside the commonest action, with the coverage–precision curve of the
confidence gate and a threshold chosen on selection states and confirmed on held-out ones."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import cast

import httpx
from fastapi.testclient import TestClient

from hint_server.app import create_app
from hint_server.settings import Settings
from rl_trainer.core.saved_states import SavedState, states_jsonl
from rl_trainer.evaluation.cli import EvalArgs
from rl_trainer.evaluation.states import (
    Scored,
    choose_threshold,
    coverage_precision,
    run,
)
from tests.helpers import distinct_requests
from tests.unit.test_gate import SURE, UNSURE, ScoringBackend


def saved(
    oracle: str | None = "forward", frame: int = 0, env: str = "BabyAI-GoToObj-v0"
) -> SavedState:
    return SavedState(env, 0, frame, 300, oracle, distinct_requests(1)[0])


def scored(confidence: float | None, agrees: bool, available: bool = True) -> Scored:
    action = "forward" if agrees else "left"
    return Scored(saved(), available, action if available else None, confidence, 0.0)


HAND_MADE = [
    scored(0.95, agrees=True),
    scored(0.85, agrees=True),
    scored(0.75, agrees=False),
    scored(0.55, agrees=True),
    scored(0.35, agrees=False),
    scored(None, agrees=False, available=False),  # a neutral hint: never answered
    scored(None, agrees=True),  # no confidence: answered only with the gate open
]


def test_coverage_and_precision_at_each_threshold_of_a_hand_made_set() -> None:
    points = coverage_precision(HAND_MADE, [0.0, 0.5, 0.8, 0.9, 0.99])
    assert [(p.answered, p.agreed) for p in points] == [(6, 4), (4, 3), (2, 2), (1, 1), (0, 0)]
    assert [round(p.coverage, 3) for p in points] == [0.857, 0.571, 0.286, 0.143, 0.0]
    assert [p.precision for p in points] == [4 / 6, 0.75, 1.0, 1.0, None]
    assert choose_threshold(points, 0.95, min_answered=1) == points[2]  # the least reaching it
    assert choose_threshold(points, 0.7, min_answered=1) == points[1]
    assert choose_threshold(points, 0.5, min_answered=1) == points[0]
    assert choose_threshold(points, 1.01, min_answered=1) is None
    # Two right answers are no evidence of 95%: too few states, no threshold.
    assert choose_threshold(points, 0.95, min_answered=3) is None
    assert choose_threshold(points, 0.7, min_answered=3) == points[1]


def write(path: Path, states: Sequence[SavedState]) -> Path:
    path.write_text(states_jsonl(states))
    return path


def states_of(n: int, env: str) -> list[SavedState]:
    """``n`` states over a run's thirds. The scoring backend answers forward in each: surely
    where the agent faces east (every 4th state), where the bot says forward too, and
    unsurely elsewhere, where the bot says right."""
    requests = distinct_requests(n)
    return [
        SavedState(env, 0, 30 * i, 30 * n, "forward" if i % 4 == 0 else "right", r)
        for i, r in enumerate(requests)
    ]


def test_saved_states_are_scored_by_level_and_stage_and_the_gate_is_calibrated(
    tmp_path: Path,
) -> None:
    heldout = states_of(12, "BabyAI-GoToObj-v0") + states_of(12, "BabyAI-PickupLoc-v0")
    heldout.append(saved(oracle=None))  # the bot gave up: left out
    selection = states_of(8, "BabyAI-GoToObj-v0")
    args = EvalArgs(
        states=(write(tmp_path / "held.jsonl", heldout),),
        calibrate_states=(write(tmp_path / "sel.jsonl", selection),),
        min_answered=2,  # the sure quarter of 8
        out=tmp_path / "out",
    )
    with TestClient(create_app(Settings(), backend=ScoringBackend())) as client:
        # A server whose own gate would hide the unsure answers: hint-eval opens it.
        service = client.app.state.service  # type: ignore[attr-defined]
        service.config = replace(service.config, min_confidence=0.99)
        table = run(cast("httpx.Client", client), args)  # a TestClient is one
    assert "24 saved states with an oracle action (1 without)" in table
    with (args.out / "states_eval.csv").open() as f:
        rows = {(r["env"], r["stage"]): r for r in csv.DictReader(f)}
    # Right where it is sure, wrong elsewhere; always right would have done better.
    assert rows[("all", "all")]["agree_pct"] == "25.0"
    assert rows[("all", "all")]["commonest"] == "right"
    assert rows[("all", "all")]["commonest_pct"] == "75.0"
    assert rows[("all", "all")]["margin_pct"] == "-50.0"
    assert rows[("all", "all")]["answered_pct"] == "100.0"
    assert float(rows[("all", "all")]["confidence_right"]) == SURE
    assert float(rows[("all", "all")]["confidence_wrong"]) == UNSURE
    assert {stage for _, stage in rows} == {"all", "early", "middle", "late"}
    assert rows[("BabyAI-PickupLoc-v0", "late")]["states"] == "4"
    expected = (6 * SURE + 18 * UNSURE) / 24  # directions 0, 1, 2, 3 in turn
    assert float(rows[("all", "all")]["confidence"]) == round(expected, 3)
    with (args.out / "coverage_precision.csv").open() as f:
        curve = {float(r["threshold"]): r for r in csv.DictReader(f)}
    assert curve[0.0]["coverage_pct"] == "100.0"
    assert curve[0.5]["coverage_pct"] == "25.0"  # the sure quarter
    assert curve[0.5]["precision_pct"] == "100.0"
    assert curve[0.0]["precision_pct"] == "25.0"
    # Chosen on the selection states: above the unsure answers; confirmed on the held-out.
    assert "--min-confidence 0.4, the least threshold with 95% precision" in table
    assert "on the 24 held-out states: 100.0% precision at 25.0% coverage" in table
