"""The cost ledger: who answered each hint, what the model spent, in summary.json and report."""

from __future__ import annotations

from pathlib import Path

import httpx
import pytest

from rl_trainer.core.client import ClientStats
from rl_trainer.core.ledger import ledger
from rl_trainer.core.local_server import local_hint_server
from rl_trainer.core.schedule import HintSchedule, ScheduleConfig
from rl_trainer.reporting.report import report
from rl_trainer.running.run import run_one
from rl_trainer.train import TrainArgs


def test_the_estimated_cost_is_the_tokens_at_the_price() -> None:
    schedule = HintSchedule(ScheduleConfig(), n_actions=7)
    schedule.asked, schedule.calls = 10, 2
    stats = ClientStats(near_hits=3)
    stats.sources.update({"cache": 2, "model": 4, "fallback": 1})
    stats.usage.update({"prompt_tokens": 1_500_000, "completion_tokens": 500_000, "model_ms": 2500})
    out = ledger(schedule, {"timeout": 1}, stats, price_per_mtok=0.2)
    assert out["answers"] == {
        "near": 3,
        "server_cache": 2,
        "model": 4,
        "student": 0,
        "local": 0,
        "neutral": 1,
    }
    assert out["total_tokens"] == 2_000_000
    assert out["estimated_cost"] == pytest.approx(0.4)
    assert out["model_seconds"] == 2.5


def test_a_local_source_answers_everything_it_was_asked_but_its_failures() -> None:
    schedule = HintSchedule(ScheduleConfig(), n_actions=7)
    schedule.asked, schedule.calls = 10, 5
    out = ledger(schedule, {"backend_error": 2}, None, price_per_mtok=1.0)
    assert out["answers"]["local"] == 8
    assert out["estimated_cost"] == 0


@pytest.mark.slow
def test_a_run_against_the_mock_server_accounts_for_every_hint(tmp_path: Path) -> None:
    args = TrainArgs(
        hints="llm",
        frames=512,
        n_envs=4,
        out=tmp_path,
        progress=False,
        plot=False,
        hint_quality=False,
        client_id="ledger-test",
    )
    with local_hint_server(["--backend", "mock"]) as url:
        result = run_one(args, 0, url)
        metrics = httpx.get(f"{url}/metrics").text
    book = result.summary["ledger"]
    answers = book["answers"]
    assert book["hints"] == sum(answers.values())  # each hint asked is answered by someone
    assert answers["model"] > 0
    assert answers["near"] > 0  # GoToObj revisits states: the near cache answers them
    assert book["model_seconds"] > 0  # the mock's time, as the server reported it
    assert book["models"]
    assert 'hintrl_client_model_seconds_total{client="ledger-test"}' in metrics
    assert "Cost ledger" in report(tmp_path)
