"""What a person reads when ``rl-trainer train`` ends: a table, and why hints were missing."""

from __future__ import annotations

import json
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
from rich.console import Console

from rl_trainer.cli import main
from rl_trainer.core.client import ClientStats
from rl_trainer.core.warm_up import WarmUp
from rl_trainer.reporting.run_summary import availability_sentence, summary_table
from rl_trainer.running.run import RunResult


def run_result(
    tmp_path: Path,
    reasons: dict[str, int],
    client: ClientStats | None,
    warm_up: WarmUp | None = None,
    asked: int = 421,
    deadline_ms: int = 2500,
) -> RunResult:
    (tmp_path / "config.json").write_text(json.dumps({"deadline_ms": deadline_ms, "n_envs": 4}))
    neutral = sum(reasons.values())
    summary: dict[str, Any] = {
        "method": "llm f=5",
        "env": "BabyAI-GoToObj-v0",
        "seed": 0,
        "frames": 2048,
        "episodes": 31,
        "window": 100,
        "final_success": 0.258,
        "frames_to_success": {"25": 1900, "50": None, "75": None, "90": None},
        "ledger": {
            "calls": 130,
            "hints": asked,
            "answers": {
                "near": 7,
                "server_cache": 3,
                "model": asked - neutral - 10,
                "local": 0,
                "neutral": neutral,
            },
            "neutral_by_reason": reasons,
        },
        "hint_quality": {
            "shown": 40,
            "matched_oracle": 0.6,
            "best_constant": {"action": "forward", "share": 0.4},
        },
    }
    return RunResult(tmp_path, summary, 150.0, client, warm_up)


def test_a_slow_server_is_named_as_the_cause_with_a_deadline_that_would_do(
    tmp_path: Path,
) -> None:
    stats = ClientStats(late_calls=3, rested_hints=409, failures=Counter(breaker_open=120))
    warm = WarmUp(hints=4, latency_s=3.33, deadline_ms=2500, given=True)
    result = run_result(tmp_path, {"timeout": 12, "unreachable": 409}, stats, warm)
    assert availability_sentence(result) == (
        "0 of 421 hints were shown: the server missed the 2.5 s deadline 12 times and was "
        "rested for the other 409; the model answers about 1.2 hints/s here, so try "
        "--deadline-ms 10000 or a GPU server (--server URL)."
    )


def test_without_a_warm_up_the_speed_comes_from_the_servers_own_timing(tmp_path: Path) -> None:
    stats = ClientStats(failures=Counter(timeout=40), usage={"model_ms": 20_000.0})
    stats.models["gemma"] = 50
    result = run_result(tmp_path, {"timeout": 300}, stats, deadline_ms=4000)
    sentence = availability_sentence(result)
    assert sentence is not None
    assert sentence.startswith("121 of 421 hints were shown: the server missed the 4 s deadline")
    assert "about 2.5 hints/s here, so try --deadline-ms 8000" in sentence


def test_a_server_that_cannot_be_reached_is_named_as_the_cause(tmp_path: Path) -> None:
    stats = ClientStats(
        rested_hints=400, failures=Counter(ConnectionRefusedError=3, breaker_open=100)
    )
    result = run_result(tmp_path, {"unreachable": 421}, stats)
    assert availability_sentence(result) == (
        "0 of 421 hints were shown: the server could not be reached or failed "
        "(ConnectionRefusedError 3 times) and was rested for the other 400 hints; check that "
        "it runs and that --server names it (its log says why it failed)."
    )


def test_when_most_hints_were_shown_nothing_more_is_said(tmp_path: Path) -> None:
    result = run_result(tmp_path, {"timeout": 200}, ClientStats())
    assert availability_sentence(result) is None  # 221 of 421 shown


def test_the_table_has_the_runs_figures(tmp_path: Path) -> None:
    stats = ClientStats(sent=120, late_answers=5)
    result = run_result(tmp_path, {"timeout": 12, "unreachable": 9}, stats)
    console = Console(record=True, width=160)
    console.print(summary_table(result))
    text = " ".join(console.export_text().split())
    for figure in (
        "frames │ 2,048",
        "wall time │ 2 min 30 s (14 frames/s)",
        "success │ 25.8% (rolling, last 31 of 31 episodes)",
        "25%: 1,900, 50%: -",
        "hints asked │ 421 in 130 calls",
        "hints shown │ 400 (95.0%)",
        "neutral, by reason │ timeout: 12, unreachable: 9",
        "60.0% of 40 compared matched the oracle; always 'forward': 40.0%",
        "model calls │ 120 sent, 390 hints computed by the model",
        "cache hits │ 3 server cache, 7 near cache (5 late answers kept)",
    ):
        assert figure in text


def test_a_student_still_unsure_is_named_as_the_cause_before_a_few_late_hints(
    tmp_path: Path,
) -> None:
    result = run_result(tmp_path, {"unsure": 300, "timeout": 2}, ClientStats())
    config = json.loads((tmp_path / "config.json").read_text())
    (tmp_path / "config.json").write_text(json.dumps({**config, "student": True}))
    assert availability_sentence(result) == (
        "119 of 421 hints were shown: the server's student was unsure 300 times (its "
        "confidence below the server's --student-min-confidence); the model labels those "
        "states in the background, so the student answers more as it learns: a longer run "
        "or a lower --student-min-confidence shows more."
    )


def test_hints_held_back_by_the_confidence_gate_are_named_as_asked_for(tmp_path: Path) -> None:
    result = run_result(tmp_path, {"unsure": 300, "timeout": 2}, ClientStats())
    config = json.loads((tmp_path / "config.json").read_text())
    (tmp_path / "config.json").write_text(json.dumps({**config, "min_confidence": 0.8}))
    assert availability_sentence(result) == (
        "119 of 421 hints were shown: 300 hints were held back as unsure (their confidence "
        "below --min-confidence 0.8, or the student's own), as asked; a lower "
        "--min-confidence shows more (hint-eval --states draws what each threshold keeps)."
    )


@pytest.mark.parametrize("gate", [None, 0.0])
def test_hints_held_back_by_a_gate_the_trainer_did_not_ask_for_are_the_servers(
    tmp_path: Path, gate: float | None
) -> None:
    result = run_result(tmp_path, {"unsure": 300, "timeout": 2}, ClientStats())
    config = json.loads((tmp_path / "config.json").read_text())
    (tmp_path / "config.json").write_text(json.dumps({**config, "min_confidence": gate}))
    assert availability_sentence(result) == (
        "119 of 421 hints were shown: 300 hints were held back as unsure by the server (its "
        "own confidence gate, HINT_MIN_CONFIDENCE, or its student's); this trainer asked for "
        "no gate."
    )


def test_the_table_has_the_students_answers_and_agreement(tmp_path: Path) -> None:
    result = run_result(tmp_path, {}, ClientStats(sent=120))
    answers = result.summary["ledger"]["answers"]
    answers["model"], answers["student"] = 11, 400
    result.summary["domain"] = "minigrid"
    result.summary["student"] = {
        "enabled": True,
        "students": [{"domain": "minigrid", "labels": 50, "agreement": 0.62}],
    }
    console = Console(record=True, width=160)
    console.print(summary_table(result))
    text = " ".join(console.export_text().split())
    assert "model calls │ 120 sent, 11 hints computed by the model" in text
    assert "student │ 400 hints answered (it agreed with the model on 62.0%)" in text


def test_a_run_without_a_student_has_no_student_row(tmp_path: Path) -> None:
    console = Console(record=True, width=160)
    console.print(summary_table(run_result(tmp_path, {}, ClientStats())))
    assert "student" not in console.export_text()


@pytest.mark.slow
@pytest.mark.parametrize("as_json", [False, True])
def test_the_cli_prints_the_table_or_with_json_the_summary(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    as_json: bool,
) -> None:
    argv = ["rl-trainer", "train", "--hints", "oracle", "--frames", "256", "--n-envs", "2"]
    argv += ["--out", str(tmp_path), "--no-progress", "--no-plot", "--torch-threads", "1"]
    monkeypatch.setattr(sys, "argv", argv + (["--json"] if as_json else []))
    main()
    out = capsys.readouterr().out
    [summary_file] = tmp_path.rglob("summary.json")
    summary = json.loads(summary_file.read_text())
    if as_json:
        assert json.loads(out[: out.rindex("}") + 1]) == summary
        assert "hint quality: of " in out
    else:
        assert "hints shown" in out
        assert f"{summary['ledger']['hints']:,} in " in out
        assert out.strip().endswith(f"summary: {summary_file}")
        assert "{" not in out
