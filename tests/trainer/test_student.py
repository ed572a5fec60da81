"""The trainer's side of the server's student (issue 28): asking a local server for one,
counting its answers, keeping its figures in summary.json and showing them in the report."""

from __future__ import annotations

import contextlib
import json
from collections import Counter
from collections.abc import Iterator, Sequence
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import orjson
import pytest

from hintrl_schemas import Hint, UnavailableReason
from rl_trainer.core.client import KEY_HEADER, ClientStats, HintClient, Response
from rl_trainer.core.hint_sources import ServerHints
from rl_trainer.core.ledger import ledger
from rl_trainer.core.local_server import local_server_args
from rl_trainer.core.schedule import HintSchedule, ScheduleConfig
from rl_trainer.core.warm_up import WarmUp
from rl_trainer.reporting.report import report, student_table
from rl_trainer.running import parts as parts_module
from rl_trainer.running import server as server_module
from rl_trainer.running.run import STUDENT_DIR, Run, RunResult, run_one, train
from rl_trainer.running.runlog import FIELDS, Episode
from rl_trainer.running.server import HintServer, hint_server_for
from rl_trainer.running.settings import prompt_options, run_dir_for
from rl_trainer.running.sweep import SweepConfigError, load_runs
from rl_trainer.train import TrainArgs
from tests.trainer.test_client import STUDENT_STATUS, fake, json_response

# Asking a local server for a student ------------------------------------------------------------


def test_the_local_server_is_asked_for_a_student_and_its_confidence() -> None:
    assert local_server_args(None, student=True) == ["--student"]
    assert local_server_args("mock", student=True, student_min_confidence=0.8) == [
        "--backend",
        "mock",
        "--student",
        "--student-min-confidence",
        "0.8",
    ]
    assert local_server_args("mock", student_min_confidence=0.8) == ["--backend", "mock"]


def fake_local_servers(monkeypatch: pytest.MonkeyPatch) -> list[list[str]]:
    """Local servers not started: each one's flags recorded, its URL a made-up one."""
    started: list[list[str]] = []

    @contextlib.contextmanager
    def server(args: Sequence[str]) -> Iterator[str]:
        started.append(list(args))
        yield "http://127.0.0.1:9"

    monkeypatch.setattr(server_module, "local_hint_server", server)
    return started


def test_the_trainers_own_server_is_started_with_the_student(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    started = fake_local_servers(monkeypatch)
    args = TrainArgs(hints="llm", backend="mock", student=True, student_min_confidence=0.7)
    with hint_server_for(args, torch_threads=2) as url:
        assert url == "http://127.0.0.1:9"
    with hint_server_for(TrainArgs(hints="llm", backend="mock")):
        pass
    student = ["--student", "--student-min-confidence", "0.7"]
    assert started == [
        ["--backend", "mock", "--torch-threads", "2", *student],
        ["--backend", "mock"],
    ]


def test_each_student_run_has_a_server_of_its_own_that_keeps_it_in_its_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A student learns from its own run alone (not from the other seeds'), and a resumed
    run takes it up from the run's folder."""
    started = fake_local_servers(monkeypatch)
    monkeypatch.setattr(server_module, "warmed_up", lambda args, url: WarmUp(2, 0.1, 3_000, False))
    trained: list[tuple[int, HintServer | None]] = []

    def fake_train(run: Run) -> RunResult:
        with run.own_server():
            trained.append((run.seed, run.server))
            assert run.config["deadline_ms"] == 3_000  # its own server's warm-up's
        return RunResult(run.run_dir)

    monkeypatch.setattr(Run, "train", fake_train)
    args = TrainArgs(hints="llm", backend="mock", student=True, seeds=(0, 1), out=tmp_path)
    train(args)
    assert [seed for seed, _ in trained] == [0, 1]
    assert all(s is not None and s.urls == "http://127.0.0.1:9" for _, s in trained)
    dirs = [flags[flags.index("--student-dir") + 1] for flags in started]
    assert dirs == [str(run_dir_for(args, seed) / STUDENT_DIR) for seed in (0, 1)]
    started.clear()
    train(replace(args, student=False, seeds=(0, 1)))  # without one, the seeds share
    assert len(started) == 1
    assert "--student-dir" not in started[0]


def test_a_student_run_has_a_folder_of_its_own(tmp_path: Path) -> None:
    llm = TrainArgs(hints="llm", out=tmp_path)
    student = TrainArgs(hints="llm", out=tmp_path, student=True)
    sure = TrainArgs(hints="llm", out=tmp_path, student=True, student_min_confidence=0.9)
    folders = {run_dir_for(a, 0) for a in (llm, student, sure)}
    assert len(folders) == 3
    assert run_dir_for(student, 0).parent.name == "ppo-llm_f1_student"


def test_a_sweep_takes_the_student_settings(tmp_path: Path) -> None:
    config = tmp_path / "sweep.yaml"
    config.write_text(
        "frames: 512\nstudent: true\nstudent_min_confidence: 0.75\n"
        "methods:\n  - {name: llm student, hints: llm}\n  - {name: llm student f=5, hints: llm,"
        " hint_every: 5}\n"
    )
    runs, _ = load_runs(config)
    assert [(a.student, a.student_min_confidence) for a, _ in runs] == [(True, 0.75)] * 2


def test_a_sweep_shares_one_server_so_its_llm_methods_agree_on_the_student(
    tmp_path: Path,
) -> None:
    config = tmp_path / "sweep.yaml"
    config.write_text(
        "frames: 512\nmethods:\n  - {name: llm, hints: llm}\n"
        "  - {name: llm student, hints: llm, student: true}\n"
    )
    with pytest.raises(SweepConfigError, match="different hint servers"):
        load_runs(config)


# The ledger ----------------------------------------------------------------------------------


def test_the_ledger_counts_the_students_answers_apart_from_the_models() -> None:
    schedule = HintSchedule(ScheduleConfig(), n_actions=7)
    schedule.asked, schedule.calls = 20, 4
    stats = ClientStats(near_hits=2)
    stats.sources.update({"cache": 3, "model": 4, "student": 6, "fallback": 5})
    stats.models["gemma"] = 4
    out = ledger(schedule, {"unsure": 4, "timeout": 1}, stats, price_per_mtok=0.0)
    answers = out["answers"]
    assert answers == {
        "near": 2,
        "server_cache": 3,
        "model": 4,
        "student": 6,
        "local": 0,
        "neutral": 5,
    }
    assert sum(answers.values()) == out["hints"]
    assert out["neutral_by_reason"] == {"timeout": 1, "unsure": 4}


# summary.json's student -------------------------------------------------------------------------


class StudentServer:
    """A hint server whose student answers states facing east, is unsure of those facing
    south, and whose model answers the rest; ``status`` answers ``GET /v1/student``."""

    def __init__(self, status: Response) -> None:
        self.status = status
        self.sent: Counter[str] = Counter()
        self.student_states: Counter[bytes] = Counter()
        self.student_asked = 0

    def key(self) -> dict[str, Any]:
        return {"id": "k1", "model": "m", "decoding": {}, "templates": {"minigrid": "t1"}}

    def __call__(self, method: str, path: str, body: bytes | None, _: Any) -> Response:
        if path == "/readyz":
            return json_response({"status": "ready", "key": self.key()})
        if path == "/v1/student":
            self.student_asked += 1
            return self.status
        assert body is not None
        hints = [self.answer(r) for r in orjson.loads(body)["requests"]]
        return json_response({"hints": hints}, headers={KEY_HEADER: "k1"})

    def answer(self, request: dict[str, Any]) -> dict[str, Any]:
        direction = request["state"]["direction"]
        if direction == 1:
            self.sent["unsure"] += 1
            return Hint.neutral(UnavailableReason.unsure).model_dump(mode="json")
        source = "student" if direction == 0 else "model"
        if source == "student":
            self.student_states[orjson.dumps(request["state"])] += 1
        self.sent[source] += 1
        answer = {"action": 2, "action_name": "forward", "available": True, "source": source}
        return answer | ({"confidence": 0.9} if source == "student" else {})


def run_against(
    server: StudentServer, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> dict[str, Any]:
    def provider(args: TrainArgs, seed: int, url: Any) -> ServerHints:
        client = HintClient(url, transport=fake(server), near_cache=args.near_cache)
        return ServerHints(client, options=prompt_options(args), deadline_ms=2500)

    monkeypatch.setattr(parts_module, "provider_for", provider)
    args = TrainArgs(
        hints="llm",
        history=0,  # so that states recur within a few hundred frames, for the near cache
        frames=256,
        n_envs=4,
        ppo_steps=64,
        out=tmp_path,
        progress=False,
        plot=False,
        hint_quality=False,
        eval_episodes=0,
    )
    summary = run_one(args, 0, "http://fake").summary
    assert summary == json.loads((run_dir_for(args, 0) / "summary.json").read_text())
    return summary


@pytest.mark.usefixtures("one_torch_thread")
def test_a_run_keeps_the_servers_student_figures_and_counts_its_answers(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    server = StudentServer(json_response(STUDENT_STATUS))
    summary = run_against(server, tmp_path, monkeypatch)
    assert summary["student"] == STUDENT_STATUS
    assert server.student_asked == 1  # once, at the end
    book = summary["ledger"]
    answers = book["answers"]
    assert server.sent["student"] > 0
    assert server.sent["model"] > 0
    assert answers["student"] == server.sent["student"]
    assert max(server.student_states.values()) > 1  # a student's state was asked again
    assert answers["model"] == server.sent["model"]
    assert answers["near"] > 0  # where the model's answers were kept
    assert book["neutral_by_reason"]["unsure"] == server.sent["unsure"]
    assert sum(answers.values()) == book["hints"]


@pytest.mark.usefixtures("one_torch_thread")
def test_an_older_server_leaves_the_student_none_and_the_run_finishes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    server = StudentServer(json_response({"detail": "Not Found"}, 404))
    summary = run_against(server, tmp_path, monkeypatch)
    assert summary["student"] is None
    assert summary["ledger"]["hints"] > 0


# The report ----------------------------------------------------------------------------------


def write_run(
    folder: Path, method: str, seed: int, *, student: dict[str, Any] | None, answers: int
) -> None:
    run = folder / "BabyAI-GoToObj-v0" / f"ppo-{method}" / f"seed{seed}"
    run.mkdir(parents=True)
    episode = Episode(10, 1.0, 10, True, 1.0, 1.0)
    rows = [",".join(FIELDS), ",".join(str(v) for v in asdict(episode).values())]
    (run / "episodes.csv").write_text("\n".join(rows) + "\n")
    ledger = {
        "calls": 10,
        "hints": 100,
        "answers": {
            "near": 10,
            "server_cache": 0,
            "model": 90 - answers,
            "student": answers,
            "local": 0,
            "neutral": 0,
        },
        "neutral_by_reason": {},
        "total_tokens": 0,
        "model_seconds": 1.0,
        "estimated_cost": 0.0,
    }
    summary = {
        "run": str(run),
        "method": method,
        "env": "BabyAI-GoToObj-v0",
        "domain": "minigrid",
        "algo": "ppo",
        "seed": seed,
        "frames": 10,
        "ledger": ledger,
        "student": student,
    }
    (run / "summary.json").write_text(json.dumps(summary))


def status(agreement: float, recent: float, *, other_domain: bool = False) -> dict[str, Any]:
    student = dict(STUDENT_STATUS["students"][0])  # type: ignore[index]
    student |= {"agreement": agreement, "recent_agreement": recent}
    others = [student | {"domain": "tictactoe", "agreement": 0.1}] if other_domain else []
    return STUDENT_STATUS | {"students": [student, *others]}


STUDENT_SECTION = "## The hint server's student"


def lines_of(text: str, head: str) -> list[str]:
    """The table rows under the section ``head``."""
    section = text.split(head)[1].split("\n## ")[0]
    return [line for line in section.splitlines() if line.startswith("| ")]


def test_the_report_shows_the_students_agreement_and_share_where_runs_had_one(
    tmp_path: Path,
) -> None:
    write_run(tmp_path, "llm_f1_student", 0, student=status(0.7, 0.8), answers=30)
    seed1 = status(0.5, 0.6, other_domain=True)  # the other domain's student is not its own
    write_run(tmp_path, "llm_f1_student", 1, student=seed1, answers=50)
    write_run(tmp_path, "llm_f1", 0, student=None, answers=0)
    text = report(tmp_path)
    head, *rows = lines_of(text, STUDENT_SECTION)
    assert head == (
        "| env | algo | method | seeds | student = teacher % | last 500 labels % "
        "| student answers % |"
    )
    assert rows == [  # 30 and 50 of each run's 100 hints asked
        "| BabyAI-GoToObj-v0 | ppo | llm_f1_student | 2 | 60.0 ± 14.1 | 70.0 ± 14.1 | 40.0 ± 14.1 |"
    ]
    ledger_head = lines_of(text, "## Cost ledger")[0]
    assert "| model | student | local |" in ledger_head


def test_without_a_student_the_report_is_as_it_was(tmp_path: Path) -> None:
    off = STUDENT_STATUS | {"enabled": False, "students": []}
    write_run(tmp_path, "llm_f1", 0, student=None, answers=0)
    write_run(tmp_path, "llm_f1_other", 0, student=off, answers=0)
    text = report(tmp_path)
    assert STUDENT_SECTION not in text
    assert lines_of(text, "## Cost ledger")[0] == (
        "| env | algo | method | calls | hints | near | server cache | model | local "
        "| neutral | tokens | model s | est. cost |"
    )
    assert student_table([]) == ""
