"""hint-eval --student-labels: the student alone, trained on the mock's hints."""

from __future__ import annotations

import csv
from collections import Counter
from pathlib import Path
from typing import Any, cast

import httpx
import pytest
import tyro
from fastapi.testclient import TestClient

from hint_server.app import create_app
from hint_server.settings import Settings
from rl_trainer.domains.minigrid import student_eval
from rl_trainer.evaluation import cli
from rl_trainer.evaluation.cli import EvalArgs
from rl_trainer.evaluation.core import rate_columns

GOTO = "BabyAI-GoToObj-v0"


def rows(path: Path) -> list[dict[str, Any]]:
    with path.open() as f:
        return list(csv.DictReader(f))


def student_args(tmp_path: Path, labels: int, heldout: int, *more: str) -> EvalArgs:
    return tyro.cli(
        EvalArgs,
        args=[
            *("--envs", GOTO, "--out", str(tmp_path)),
            *("--student-labels", str(labels), "--student-heldout", str(heldout)),
            *more,
        ],
    )


@pytest.fixture(scope="module")
def mock_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[str, Path]:
    out = tmp_path_factory.mktemp("student")
    with TestClient(create_app(Settings(backend="mock"))) as client:
        table = student_eval.run(cast(httpx.Client, client), student_args(out, 160, 40))
    return table, out


def test_the_student_learns_the_mocks_rule(mock_run: tuple[str, Path]) -> None:
    _, out = mock_run
    curve = rows(out / "student_eval_curve.csv")
    assert int(curve[-1]["labels"]) == 160  # GoTo: the mock answers every state
    assert float(curve[-1]["recent_agree_pct"]) >= 70
    states = rows(out / "student_eval_states.csv")
    assert len(states) == 40
    agree = sum(s["student"] == s["model"] for s in states) / len(states)
    constant = Counter(s["model"] for s in states).most_common(1)[0][1] / len(states)
    assert agree >= 0.8
    assert agree > constant  # more than a constant answer would get


def test_the_table_has_every_source_and_the_states_recompute_it(
    mock_run: tuple[str, Path],
) -> None:
    table, out = mock_run
    summary = {(r["source"], r["against"]): r for r in rows(out / "student_eval.csv")}
    assert set(summary) == {
        ("model", "bot"),
        ("student ≥ 0", "bot"),
        ("student ≥ 0", "model"),
        ("student ≥ 0.6", "bot"),
        ("student ≥ 0.6", "model"),
        ("uniform", "bot"),
        ("always forward", "bot"),
    }
    for source, against in summary:
        assert f"| {source} | {against} |" in table
    states = rows(out / "student_eval_states.csv")
    assert all(int(s["seed"]) >= student_eval.HELDOUT_SEED for s in states)
    bot_hits = sum(s["student"] == s["bot"] for s in states)
    assert float(summary[("student ≥ 0", "bot")]["agree_all_pct"]) == round(100 * bot_hits / 40, 1)
    confident = [s for s in states if float(s["student_confidence"]) >= 0.6]
    assert float(summary[("student ≥ 0.6", "bot")]["coverage_pct"]) == round(
        100 * len(confident) / 40, 1
    )
    forward = sum(s["bot"] == "forward" for s in states)
    assert float(summary[("always forward", "bot")]["agree_all_pct"]) == round(
        100 * forward / 40, 1
    )
    uniform = sum(float(s["uniform_p"]) for s in states)
    assert float(summary[("uniform", "bot")]["agree_all_pct"]) == pytest.approx(
        100 * uniform / 40, abs=0.1
    )


def test_a_server_that_answers_with_its_own_student_is_refused(tmp_path: Path) -> None:
    # Its misses come back as the student's (or unsure), not as the model's labels.
    with (
        TestClient(create_app(Settings(backend="mock", student=True))) as client,
        pytest.raises(SystemExit, match="without --student"),
    ):
        student_eval.run(cast(httpx.Client, client), student_args(tmp_path, 8, 8))


def test_one_prompt_variant_is_taken_from_the_options_given(tmp_path: Path) -> None:
    args = student_args(tmp_path, 8, 8, "--promptings", "few_shot")
    assert student_eval.one_variant(args) == {"prompting": "few_shot"}
    args = student_args(tmp_path, 8, 8, "--abstractions", "primitive", "subgoal")
    with pytest.raises(SystemExit, match="one --abstractions"):
        student_eval.one_variant(args)


def test_the_student_mode_is_minigrids_alone(tmp_path: Path) -> None:
    args = student_args(tmp_path, 8, 8, "--domain", "tictactoe")
    with pytest.raises(
        SystemExit, match="--student-labels, --student-heldout is not an option of domain tictactoe"
    ):
        cli.run(args)


def test_a_rate_of_nothing_is_empty_cells() -> None:
    assert rate_columns("coverage", 0, 0) == {"coverage_pct": "", "coverage_ci": ""}


def test_the_students_label_batch_is_its_own_not_the_requests_per_post(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    batches: list[int] = []
    train = student_eval.train

    def recording(student: Any, labelled: Any, batch_size: int) -> Any:
        batches.append(batch_size)
        return train(student, labelled, batch_size)

    monkeypatch.setattr(student_eval, "train", recording)
    args = student_args(tmp_path, 8, 4, "--batch-size", "3", "--student-label-batch", "5")
    with TestClient(create_app(Settings(backend="mock"))) as client:
        student_eval.evaluate(cast(httpx.Client, client), args)
    assert batches == [5]
