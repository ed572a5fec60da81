"""The student hinter in training (issue 28): the embedded model at f=5, with the student.

PPO on BabyAI-GoToObj, 8 envs, the trainer on one torch thread and the hint server (its
default backend, the embedded Gemma 3 270M, ``--torch-threads 1``) on the other core, as in
``benchmarks/trainer.py --embedded``; a fresh server per row, so the student and both caches
start empty. For each history length: the wall time against unhinted training, the share of
the due hints shown, the model's prompts per 1,000 frames (``GET /v1/student``'s count, the
background teacher's included), the student's share of the answers, student = teacher (each
label compared with the student's prediction before it trains on it), and hint = bot on the
states the agent visited (the trainer's hint-quality sample; the best constant action
beside it). ``--without`` adds the same rows without the student, at ``--without-frames``
(the model then answers every miss while the trainer waits: at 50,000 frames a row takes an
hour or more here, BENCHMARKS.md's "Trainer, embedded model").

Nothing else should run on the machine meanwhile: every figure is a wall time on 2 cores.

``--pipeline-frames N``: then the thesis's pipeline (one blocking completion call per env that
is due, no batching, no cache; ``benchmarks/trainer.py``'s) against hintrl with its student
in front of the same model server, a mock OpenAI-compatible server with a set latency
(``--pipeline-latency-ms``) per completion and no cost of its own: frames/s and the model
server's completions, over the same run. ``--pipeline-server URL``: the same against a real
server (llama.cpp's, one slot), the thesis's side over ``--pipeline-thesis-frames`` (every
due env blocks on its call, so its frames/s holds over a short run), and unhinted training
beside; its own section of BENCHMARKS.md.

    python benchmarks/student.py [--frames 50000] [--histories 0 4] [--aligned]
        [--teacher-rate 1] [--without --without-frames 4096]
        [--pipeline-frames 16384 --pipeline-latency-ms 50]
    python benchmarks/student.py --pipeline-frames 50000 --pipeline-thesis-frames 2048 \
        --pipeline-server URL [--pipeline-slots 1] [--pipeline-grammar]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any, NamedTuple

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks.report import machine, update_section  # noqa: E402
from rl_trainer.core.local_server import local_hint_server  # noqa: E402
from rl_trainer.running.run import run_one  # noqa: E402
from rl_trainer.train import TrainArgs  # noqa: E402

HEADER = (
    "| case | frames | wall s | frames/s vs no hints | due hints shown | model prompts per "
    "1,000 frames | prompt-level hits | student answers | student = teacher (last 500) | "
    "hint = bot (best constant) |\n"
    "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
)


def timed(args: TrainArgs, server: str | None) -> tuple[float, dict[str, Any]]:
    started = time.perf_counter()
    result = run_one(args, 0, server)
    return time.perf_counter() - started, result.summary


def _pct(value: float | None) -> str:
    return "–" if value is None else f"{100 * value:.1f}%"


def row(label: str, frames: int, wall_s: float, none_s: float, summary: dict[str, Any]) -> str:
    ledger = summary["ledger"]
    asked = max(ledger["hints"], 1)
    student = summary.get("student") or {}
    students = student.get("students") or []
    labels = sum(s["labels"] for s in students)
    agreed = (
        sum(s["agreement"] * s["labels"] for s in students if s["agreement"] is not None) / labels
        if labels
        else None
    )
    recent = students[0]["recent_agreement"] if students else None
    prompts = student.get("model_prompts")
    if prompts is None:  # without a student: the model answers the trainer waited for
        prompts = ledger["answers"]["model"]
    hits = (student.get("prompt_cache") or {}).get("hits")
    quality = summary.get("hint_quality") or {}
    best = (quality.get("best_constant") or {}).get("share")
    bot = quality.get("matched_oracle")
    agreement = f"{_pct(agreed)} ({_pct(recent)}) of {labels:,}" if students else "–"
    return (
        f"| {label} | {frames:,} | {wall_s:,.0f} | {none_s / frames * frames / wall_s:.2f} | "
        f"{_pct(1 - ledger['answers']['neutral'] / asked)} | {prompts / frames * 1000:.1f} | "
        f"{'–' if hits is None else f'{hits:,}'} | "
        f"{_pct(ledger['answers'].get('student', 0) / asked)} | {agreement} | "
        f"{_pct(bot)} ({_pct(best)}) |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=50_000)
    parser.add_argument("--histories", type=int, nargs="+", default=[0, 4])
    parser.add_argument("--aligned", action="store_true", help="also --cadence aligned, p=0")
    parser.add_argument(
        "--teacher-rate",
        type=float,
        default=None,
        help="also a p=0 row with the teacher capped at this many model calls a second",
    )
    parser.add_argument("--without", action="store_true", help="also rows without the student")
    parser.add_argument("--without-frames", type=int, default=4096)
    parser.add_argument("--pipeline-frames", type=int, default=0)
    parser.add_argument("--pipeline-latency-ms", type=float, default=50.0)
    parser.add_argument(
        "--pipeline-server",
        default=None,
        help="only the pipeline comparison, against this running OpenAI-compatible server "
        "(llama.cpp's, one slot) instead of the mock; its own section of BENCHMARKS.md",
    )
    parser.add_argument(
        "--pipeline-slots",
        type=int,
        default=1,
        help="with --pipeline-server: its slots, the hint server's --openai-max-in-flight",
    )
    parser.add_argument(
        "--pipeline-thesis-frames",
        type=int,
        default=0,
        help="the thesis's side only this many frames (0: --pipeline-frames): every due env "
        "blocks on its call, so its frames/s holds over a short run, while the student's "
        "side needs a run long enough for a slow model's answers to come back",
    )
    parser.add_argument(
        "--pipeline-grammar",
        action="store_true",
        help="with --pipeline-server: both sides hold the answer to the allowed actions with "
        "a llama.cpp grammar (the hint server's --openai-constraint grammar); the untuned "
        "model's free answers list every action and parse as none",
    )
    parser.add_argument("--no-write", action="store_true", help="print only")
    cli = parser.parse_args()
    if cli.pipeline_server and cli.pipeline_frames <= 0:
        parser.error("--pipeline-server needs --pipeline-frames N (N > 0)")
    base = TrainArgs(
        env="BabyAI-GoToObj-v0",
        frames=cli.frames,
        out=Path(tempfile.mkdtemp(prefix="hintrl-student-")),
        progress=False,
        plot=False,
        n_envs=8,
        eval_episodes=0,
        torch_threads=1,  # the hint server takes the other core
    )
    if cli.pipeline_server:
        real_server(base, cli)
        return
    loads = [load()]
    timed(replace(base, frames=2048, name="warm-up"), None)  # imports, allocator, threads
    none_s, _ = timed(replace(base, name="none", hint_quality=False), None)
    dashes = " – |" * 6
    lines = [HEADER, f"| no hints | {cli.frames:,} | {none_s:,.0f} | 1.00 |{dashes}"]
    print(lines[-1], flush=True)
    cases: list[tuple[str, TrainArgs, list[str]]] = []
    llm = replace(base, hints="llm", hint_every=5)
    for p in cli.histories:
        cases.append((f"student, f=5, p={p}", replace(llm, history=p), ["--student"]))
    if cli.aligned:
        aligned = replace(llm, history=0, cadence="aligned")
        cases.append(("student, f=5, p=0, aligned cadence", aligned, ["--student"]))
    if cli.teacher_rate:
        capped = ["--student", "--student-teacher-rate", str(cli.teacher_rate)]
        label = f"student, f=5, p=0, teacher at most {cli.teacher_rate:g} calls/s"
        cases.append((label, replace(llm, history=0), capped))
    if cli.without:
        for p in cli.histories:
            args = replace(llm, history=p, frames=cli.without_frames)
            cases.append((f"no student, f=5, p={p}", args, []))
    for label, args, flags in cases:
        unhinted_s = none_s * args.frames / cli.frames
        with local_hint_server(["--torch-threads", "1", *flags]) as url:
            name = label.replace(",", "").replace("/", " per ")
            wall_s, summary = timed(replace(args, name=name), url)
        lines.append(row(label, args.frames, wall_s, unhinted_s, summary))
        print(lines[-1], flush=True)
    pipeline = against_pipeline(base, cli) if cli.pipeline_frames else []
    loads.append(load())
    body = "\n\n".join(
        [
            machine(),
            f"Load average at the start and the end: {'; '.join(loads)}.",
            "Command: `python benchmarks/student.py "
            + " ".join(sys.argv[1:])
            + "`. PPO on BabyAI-GoToObj-v0, 8 envs, the trainer on 1 torch thread and the "
            "hint server's embedded Gemma 3 270M (`--torch-threads 1`, `--student` where the "
            "row says so, confidence 0.6) on the other core, a fresh server per row. The "
            "frames/s ratio is against the unhinted run scaled to the row's frames. Model "
            "prompts count the background teacher's; hint = bot is the trainer's sample of "
            "shown hints against the BabyAI bot on the states the agent visited.",
            "\n".join(lines),
            *pipeline,
        ]
    )
    print(body)
    if not cli.no_write:
        update_section(ROOT / "BENCHMARKS.md", "trainer-student", "Trainer, student hinter", body)


def real_server(base: TrainArgs, cli: argparse.Namespace) -> None:
    """The pipeline comparison alone, on a real model server the user started."""
    loads = [load()]
    lines = against_pipeline(base, cli)
    loads.append(load())
    body = "\n\n".join(
        [
            machine(),
            f"Load average at the start and the end: {'; '.join(loads)}.",
            "Command: `python benchmarks/student.py " + " ".join(sys.argv[1:]) + "`, against "
            f"an OpenAI-compatible server at {cli.pipeline_server} (its completions counted "
            "by the callers: the thesis's pipeline's hints asked, the hint server's model "
            "prompts). PPO on BabyAI-GoToObj-v0, 8 envs, the trainer on 1 torch thread.",
            *lines,
        ]
    )
    print(body)
    if not cli.no_write:
        title = "Trainer, student against the thesis's pipeline on a real model server"
        update_section(ROOT / "BENCHMARKS.md", "trainer-student-real", title, body)


class PipelineRow(NamedTuple):
    label: str
    frames: int
    frames_per_s: float
    completions: int
    shown: float


def against_pipeline(base: TrainArgs, cli: argparse.Namespace) -> list[str]:
    """The thesis's pipeline and hintrl with its student on one model server (the mock, or
    ``--pipeline-server``'s): the table and its sentence; on a real server, unhinted
    training at the same settings beside."""
    import multiprocessing

    from benchmarks.trainer import PRIMITIVE, _openai_mock, thesis_pipeline_run
    from rl_trainer.core.local_server import free_port

    calls = multiprocessing.get_context("spawn").Value("i", 0)
    mock = None
    if cli.pipeline_server:
        url = cli.pipeline_server.rstrip("/")
    else:
        port = free_port()
        mock = multiprocessing.get_context("spawn").Process(
            target=_openai_mock, args=(port, cli.pipeline_latency_ms, calls), daemon=True
        )
        mock.start()
        url = f"http://127.0.0.1:{port}/v1"
    args = replace(
        base,
        frames=cli.pipeline_frames,
        hints="llm",
        hint_every=5,
        history=0,
        abstraction=PRIMITIVE["abstraction"],
        hint_quality=False,
    )
    rows: list[PipelineRow] = []
    try:
        if mock is not None:
            wait_for_port(port)
        else:
            # Unhinted at the pipeline's own settings, after a short warm-up run (the
            # process's first training run pays its imports), as the main rows have.
            unhinted = replace(args, name="no hints", hints="none")
            timed(replace(unhinted, frames=2048), None)
            unhinted_s, _ = timed(unhinted, None)
        grammar = mock is None and cli.pipeline_grammar
        thesis_args = replace(args, name="thesis", frames=cli.pipeline_thesis_frames or args.frames)
        fps, thesis = thesis_pipeline_run(thesis_args, url, grammar)
        # One blocking completion per hint asked; the mock counts its own.
        thesis_calls = calls.value if mock is not None else thesis["ledger"]["hints"]
        rows.append(
            PipelineRow(
                "the thesis's pipeline", thesis_args.frames, fps, thesis_calls, shown(thesis)
            )
        )
        flags = ["--backend", "openai", "--openai-base-url", url, "--model", "m", "--student"]
        if mock is None:
            flags += ["--openai-max-in-flight", str(cli.pipeline_slots)]
        if grammar:
            flags += ["--openai-constraint", "grammar"]
        with local_hint_server(flags) as server:
            wall_s, ours = timed(replace(args, name="hintrl student"), server)
        ours_calls = (
            calls.value - thesis_calls if mock is not None else ours["student"]["model_prompts"]
        )
        rows.append(
            PipelineRow(
                "hintrl, its student in front",
                args.frames,
                args.frames / wall_s,
                ours_calls,
                shown(ours),
            )
        )
        students = (ours.get("student") or {}).get("students") or []
        if not sum(s["labels"] for s in students):
            # Seen against llama.cpp with one slot: before --openai-max-in-flight a batch's
            # calls timed out waiting for the slot; without a grammar the untuned model's
            # answers parsed as none; over 2,048 frames the run ended (in 3 s) before the
            # model's first batch of 32 came back.
            raise SystemExit(
                "the hint server's model answered nothing (no labels): a row of neutral hints "
                "is no comparison; check --pipeline-slots against the server's slots, "
                "--pipeline-grammar, and that --pipeline-frames outlasts the model's first batch"
            )
    finally:
        if mock is not None:
            mock.terminate()
            mock.join()
    where = (
        f"one mock model server ({cli.pipeline_latency_ms:.0f} ms a completion, no cost of its own)"
        if mock is not None
        else f"one model server ({cli.pipeline_server}"
        + (", both sides' answers held to the actions by a grammar)" if grammar else ")")
    )
    counted = "" if mock is not None else " (hintrl's: as its batches return, a lower bound)"
    table = [
        f"| pipeline | frames | frames/s | model completions{counted} | per 1,000 frames "
        "| due hints shown |",
        "|---|---:|---:|---:|---:|---:|",
        *(
            f"| {r.label} | {r.frames:,} | {r.frames_per_s:,.0f} | {r.completions:,} "
            f"| {1000 * r.completions / r.frames:,.1f} | {_pct(r.shown)} |"
            for r in rows
        ),
    ]
    thesis_row, our_row = rows
    speedup = our_row.frames_per_s / thesis_row.frames_per_s
    print("\n".join(table), flush=True)
    if thesis_row.frames == our_row.frames:
        frames = f"{our_row.frames:,}"
        completions = f"{our_row.completions:,} completions against {thesis_row.completions:,}"
    else:
        frames = f"{thesis_row.frames:,} (the thesis's side) and {our_row.frames:,} (hintrl's)"
        completions = (
            f"{1000 * our_row.completions / our_row.frames:,.1f} completions per 1,000 frames "
            f"against {1000 * thesis_row.completions / thesis_row.frames:,.1f}"
        )
    out = [
        f"Against the thesis's pipeline on {where}, PPO 8 envs, f=5, p=0, {frames} frames: "
        f"hintrl with its student trains **{speedup:.1f}×** as fast, with {completions}, "
        f"and shows {_pct(our_row.shown)} of its due hints against "
        f"{_pct(thesis_row.shown)}.",
        "\n".join(table),
    ]
    if mock is None:
        out.append(
            f"Unhinted, the same PPO on this machine: {args.frames / unhinted_s:,.0f} frames/s "
            f"over {args.frames:,} frames: hintrl's side ran at "
            f"{our_row.frames_per_s * unhinted_s / args.frames:.2f} of it."
        )
    return out


def shown(summary: dict[str, Any]) -> float:
    """The share of the due hints that carried an action."""
    ledger = summary["ledger"]
    return 1 - float(ledger["answers"]["neutral"]) / max(ledger["hints"], 1)


def wait_for_port(port: int, timeout_s: float = 30.0) -> None:
    import http.client

    deadline = time.monotonic() + timeout_s
    while True:
        try:
            http.client.HTTPConnection("127.0.0.1", port, timeout=1).connect()
            return
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


def load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"{one:.1f}, {five:.1f}, {fifteen:.1f}"


if __name__ == "__main__":
    main()
