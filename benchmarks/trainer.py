"""Trainer throughput: PPO frames/s on BabyAI-GoToObj with 8 envs, with and without hints.

In one run, on one machine, after an untimed warm-up, in ``--rounds`` interleaved rounds
(every case once, then every case again: the machine's speed drifts between runs, and this
spreads the drift over every case alike; each row is the case's median run):

- no hints (the reference), and no hints with SubprocVecEnv (the reference of the oracle
  over subprocesses);
- the oracle at f=1 (the BabyAI bot in every env, every step), in one process, in one
  process with BabyAI's own breadth-first search instead of ours (the same actions), and
  with ``--vec subproc`` (the bot then plans in the workers);
- random hints at f=1 and f=5, drawn in process: hints that cost nothing to make, so what
  the hint keys in the observation cost by themselves;
- hints from a hint server (mock backend, its own process) with a warm cache: each case's
  client trains once untimed with the same seed against the same server, so its near cache
  and the server's cache hold the run's states, then once per round: at f=1 and f=5 with
  the near cache (the default), f=5 with the aligned cadence, and f=1 without the near
  cache (every hint crosses the wire);
- a server whose backend takes ten times the deadline (RELIABILITY.md);

then once each:

- what a user would otherwise write, the thesis's pipeline: one blocking OpenAI-compatible
  completion call per env that is due, no batching, no cache, against hintrl on the same
  model server (``hint-server --backend openai`` in front of it): a mock OpenAI-compatible
  server with a set latency per completion (hintrl with its cache cold, then warm, and cold
  again with ``--cadence aligned``); ``benchmarks/student.py --pipeline-server`` runs the
  comparison against a real one, llama.cpp's.

``--embedded``: instead, the embedded model (the server's default backend, on the CPU) at f=5
for history p = 0 and p = 4, each against a fresh server (both caches cold at the start, as
a real run starts): the wall time against unhinted training, the model's answers per 1,000
frames, the near and server cache hit rates, and the hints not shown, by reason.

Before them, the transports on the same server: one batch of 8 Minigrid states per call
with httpx, urllib3 and http.client. Prints a table and writes it into BENCHMARKS.md, and
the ratio against the thesis's pipeline at the top of it.

    python benchmarks/trainer.py [--frames 16384] [--openai-latency-ms 50]
    python benchmarks/trainer.py --embedded [--embedded-frames 50000] [--histories 0 4]
        [--embedded-deadline-ms 5000]
"""

from __future__ import annotations

import argparse
import http.client
import json
import multiprocessing
import os
import sys
import tempfile
import time
import urllib.parse
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

import httpx
import orjson

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks.report import machine, update_section  # noqa: E402
from hintrl_schemas import DOMAINS, Hint, UnavailableReason  # noqa: E402
from hintrl_schemas.domains.minigrid import MinigridAbstraction  # noqa: E402
from rl_trainer.core.client import HTTPTransport  # noqa: E402
from rl_trainer.core.hint_sources import HintQuery  # noqa: E402
from rl_trainer.core.local_server import free_port, local_hint_server  # noqa: E402
from rl_trainer.core.warm_up import DEFAULT_DEADLINE_MS  # noqa: E402
from rl_trainer.running.run import run_one  # noqa: E402
from rl_trainer.train import TrainArgs  # noqa: E402

TARGETS = (
    "Targets (mock, warm cache): hinted / unhinted frames/s at least 0.95 at f=5 and 0.90 at "
    "f=1; the oracle at f=1 at least 0.75. With the near cache a warm state costs no round "
    "trip, only its key (the request's canonical form, hashed). The per-episode cadence (the "
    "thesis's, the default) desynchronises the envs, so at f=5 some env is due at about 83% "
    "of the vector steps (1 − (4/5)^8 with 8 envs); `--cadence aligned` makes f=5 one call "
    "every 5 vector steps."
)


@dataclass(frozen=True)
class Case:
    label: str
    frames_per_s: float
    hint_available: float | None
    near_hit_rate: float | None = None
    server_hit_rate: float | None = None
    client_p50_ms: float | None = None
    model_calls: int | None = None
    frames: int | None = None
    spread: tuple[float, float] | None = None
    """The lowest and highest frames/s over the rounds (the median is ``frames_per_s``)."""


def timed(args: TrainArgs, server: str | None) -> tuple[float, dict[str, Any]]:
    started = time.perf_counter()
    result = run_one(args, 0, server)
    return args.frames / (time.perf_counter() - started), result.summary


def _cell(value: float | None, digits: int = 2) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def server_case(label: str, fps: float, summary: dict[str, Any], **extra: Any) -> Case:
    client = summary["client"]
    answered = sum(client["sources"].values())
    return Case(
        label,
        fps,
        summary["hint_available"],
        client["near_hit_rate"],
        client["sources"].get("cache", 0) / answered if answered else None,
        client["latency_ms_p50"] if answered else None,
        **extra,
    )


# Transports ----------------------------------------------------------------------------------


def transports(url: str, calls: int) -> dict[str, float]:
    """Milliseconds per call of one batch of 8 distinct Minigrid states (all cache hits)."""
    import urllib3

    from tests.helpers import distinct_requests

    body = orjson.dumps({"requests": distinct_requests(8)})
    headers = {"content-type": "application/json"}
    parts = urllib.parse.urlsplit(url)
    hx = httpx.Client(base_url=url)
    pool = urllib3.HTTPConnectionPool(parts.hostname or "", parts.port, maxsize=1, retries=False)
    # The client's own transport: http.client kept alive, reopened when the server closed it
    # while the other clients were measured.
    conn = HTTPTransport(url, 2.0)

    def with_httpx() -> bytes:
        return hx.post("/v1/hints", content=body, headers=headers).content

    def with_urllib3() -> bytes:
        return bytes(pool.request("POST", "/v1/hints", body=body, headers=headers).data)

    def with_http_client() -> bytes:
        return conn.request("POST", "/v1/hints", body, headers).body

    out: dict[str, float] = {}
    for _ in range(2):  # twice, interleaved: the machine drifts
        for name, call in (
            ("httpx", with_httpx),
            ("urllib3", with_urllib3),
            ("http.client", with_http_client),
        ):
            for _ in range(50):
                call()
            started = time.perf_counter()
            for _ in range(calls):
                call()
            ms = (time.perf_counter() - started) / calls * 1000
            out[name] = min(out.get(name, ms), ms)
    hx.close()
    conn.close()
    return out


# The thesis's pipeline -----------------------------------------------------------------------


def _openai_mock(port: int, latency_ms: float, calls: Any) -> None:
    """An OpenAI-compatible completions server that answers ``forward`` after a set latency
    per request (threads: concurrent requests wait together, as on a batching server)."""

    class Handler(BaseHTTPRequestHandler):
        protocol_version = "HTTP/1.1"

        def log_message(self, *_: Any) -> None:
            pass

        def do_GET(self) -> None:
            self._send({"object": "list", "data": [{"id": "m", "object": "model"}]})

        def _send(self, value: Any) -> None:
            body = json.dumps(value).encode()
            self.send_response(200)
            self.send_header("content-type", "application/json")
            self.send_header("content-length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def do_POST(self) -> None:
            self.rfile.read(int(self.headers.get("content-length", 0)))
            time.sleep(latency_ms / 1000)
            with calls.get_lock():
                calls.value += 1
            self._send({"choices": [{"index": 0, "text": " forward"}]})

    ThreadingHTTPServer(("127.0.0.1", port), Handler).serve_forever()


class ThesisPipeline:
    """What the thesis did: for each env due, render its prompt and make one blocking
    completion call, parse the answer; no batching, no cache. The completion is asked as
    the openai backend asks it (16 tokens, one line) and goes through the hint server's own
    parser, so that the two pipelines differ in how often they call the model, not in which
    answers they accept (an exact match took none of this model's). ``grammar``: the answer
    held to the allowed ones by a llama.cpp GBNF grammar, as ``--openai-constraint grammar``
    holds the hint server's."""

    needs_oracle = False

    def __init__(self, base_url: str, grammar: bool = False) -> None:
        self._grammar = grammar
        parts = urllib.parse.urlsplit(base_url)
        self._conn = http.client.HTTPConnection(parts.hostname or "", parts.port, timeout=10)
        self._path = parts.path.rstrip("/") + "/completions"

    def hints(self, queries: Sequence[HintQuery]) -> list[Hint]:
        from hint_server.backends.base import BackendAnswer
        from hint_server.backends.openai import gbnf_choice
        from hint_server.parsing import parse_answer
        from hint_server.prompts import render
        from rl_trainer.domains.base import wire_request

        out = []
        for q in queries:
            spec = DOMAINS[q.domain]
            request = spec.request_model.model_validate(
                wire_request(q.domain, q.state, q.goal, history=q.history, options=PRIMITIVE)
            )
            prompt = render(spec, request)
            body: dict[str, Any] = {
                "model": "m",
                "prompt": prompt.text,
                "max_tokens": 16,
                "temperature": 0,
                "stop": ["\n"],
            }
            if self._grammar:
                body["grammar"] = gbnf_choice(list(prompt.allowed_answers))
            self._conn.request(
                "POST", self._path, orjson.dumps(body), {"content-type": "application/json"}
            )
            text = orjson.loads(self._conn.getresponse().read())["choices"][0]["text"]
            proposal = parse_answer(spec, request, BackendAnswer(text))
            if proposal is not None:
                out.append(
                    Hint(
                        action=proposal.action,
                        action_name=proposal.action_name,
                        available=True,
                        source="model",
                    )
                )
            else:
                out.append(Hint.neutral(UnavailableReason.invalid_output))
        return out


class WarmServer:
    """``args`` trained again and again with the same seed and one client: the first run
    (untimed) fills the server's cache and the client's near cache; every later one (its
    stats reset) is timed."""

    def __init__(self, label: str, args: TrainArgs, url: str) -> None:
        self.label, self.args, self.url = label, args, url
        self._client: Any = None
        self._warm = False

    def _one_client(self, *a: Any, **kw: Any) -> Any:
        from rl_trainer.core.client import ClientStats, HintClient

        if self._client is None:
            self._client = HintClient(*a, **kw)
        self._client.stats = ClientStats()
        return self._client

    def __call__(self) -> Case:
        from rl_trainer.running import parts as train_module

        original = vars(train_module)["HintClient"]
        vars(train_module)["HintClient"] = self._one_client
        try:
            if not self._warm:
                timed(replace(self.args, name=f"{self.args.name} cold"), self.url)
                self._warm = True
            fps, summary = timed(self.args, self.url)
        finally:
            vars(train_module)["HintClient"] = original
        return server_case(self.label, fps, summary)


def in_rounds(measures: Sequence[Callable[[], Case]], rounds: int) -> list[Case]:
    """Every measure ``rounds`` times, interleaved (all once, then all again), so that the
    machine's drift falls on every case alike; each case's median run, with the spread."""
    runs: list[list[Case]] = [[] for _ in measures]
    for r in range(rounds):
        for i, measure in enumerate(measures):
            runs[i].append(measure())
            print(f"round {r + 1}: {runs[i][-1]}", flush=True)
    out = []
    for cases in runs:
        ordered = sorted(cases, key=lambda c: c.frames_per_s)
        median = ordered[len(ordered) // 2]
        spread = (ordered[0].frames_per_s, ordered[-1].frames_per_s)
        out.append(replace(median, spread=spread))
    return out


def near_warm_only(base: TrainArgs) -> None:
    """A short run of its own: no hints against the server at f=1 and f=5 with both caches
    warm (``--near-warm``); its table goes into its own section."""
    loads = [load()]
    rows = []
    fps_none, _ = timed(replace(base, name="none"), None)
    with local_hint_server(["--backend", "mock"]) as url:
        for k in (1, 5):
            args = replace(base, hints="llm", deadline_ms=1000, hint_every=k, name=f"near f={k}")
            rows.append(
                WarmServer(f"server f={k} (mock, near and server caches warm)", args, url)()
            )
    fps_again, _ = timed(replace(base, name="none-again"), None)
    loads.append(load())
    ref = (fps_none + fps_again) / 2
    lines = [
        "| case | frames/s | vs no hints | hint available | near hits | server cache hits |",
        "|---|---:|---:|---:|---:|---:|",
        f"| no hints (mean of first and last) | {ref:,.0f} | 1.00 | – | – | – |",
    ]
    for c in rows:
        lines.append(
            f"| {c.label} | {c.frames_per_s:,.0f} | {c.frames_per_s / ref:.2f} | "
            f"{_cell(c.hint_available)} | {_cell(c.near_hit_rate)} | {_cell(c.server_hit_rate)} |"
        )
    body = "\n\n".join(
        [
            machine(),
            f"Load average at the start and the end: {'; '.join(loads)}.",
            f"Command: `python benchmarks/trainer.py --near-warm --frames {base.frames}`: the "
            "same settings as the Trainer section; one client trains twice with the same seed, "
            "the second run is timed, so its near cache holds every state of the run.",
            "\n".join(lines),
        ]
    )
    print(body)
    update_section(ROOT / "BENCHMARKS.md", "trainer-near", "Trainer, near cache warm", body)


def embedded_only(base: TrainArgs, frames: int, histories: Sequence[int]) -> None:
    """The embedded model at f=5 for each history length, both caches cold at the start.

    Each row takes about an hour on 2 cores, so the section is rewritten after every row:
    a run stopped part way leaves the rows it finished, marked as such.
    """
    loads = [load()]
    timed(replace(base, frames=2048, name="warm-up"), None)  # imports, allocator, threads
    fps_none, _ = timed(replace(base, frames=frames, name="none"), None)
    none_s = frames / fps_none
    lines = [
        "| case | frames | wall s | vs no hints | hints asked | model answers per 1,000 "
        "frames | near hits | server cache hits | shown | not shown, by reason |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|",
        f"| no hints | {frames:,} | {none_s:,.0f} | 1.00 | – | – | – | – | – | – |",
    ]
    for done, p in enumerate(histories, start=1):
        # The server's own default backend (the embedded model) on the other core.
        with local_hint_server(["--torch-threads", "1"]) as url:
            args = replace(base, frames=frames, hints="llm", hint_every=5, history=p)
            fps, summary = timed(replace(args, name=f"embedded p={p}"), url)
        ledger = summary["ledger"]
        answers, hints = ledger["answers"], max(ledger["hints"], 1)
        reasons = ", ".join(f"{k} {v:,}" for k, v in ledger["neutral_by_reason"].items())
        lines.append(
            f"| embedded model f=5, history p={p} | {frames:,} | {frames / fps:,.0f} | "
            f"{frames / fps / none_s:.1f} | {ledger['hints']:,} | "
            f"{answers['model'] / frames * 1000:.1f} | {answers['near'] / hints:.2f} | "
            f"{answers['server_cache'] / hints:.2f} | {summary['hint_available']:.2f} | "
            f"{reasons or '–'} |"
        )
        print(lines[-1], flush=True)
        write_embedded(base, frames, histories, [*loads, load()], lines, histories[done:])


def write_embedded(
    base: TrainArgs,
    frames: int,
    histories: Sequence[int],
    loads: Sequence[str],
    lines: Sequence[str],
    pending: Sequence[int],
) -> None:
    """Write the embedded section with the rows finished so far."""
    status = (
        f" Still running when this was written: history p = {', '.join(map(str, pending))}."
        if pending
        else ""
    )
    body = "\n\n".join(
        [
            machine(),
            f"Load average at the start and the end: {'; '.join(loads)}. {load_note(loads)}",
            f"Command: `python benchmarks/trainer.py --embedded --embedded-frames {frames} "
            f"--histories {' '.join(map(str, histories))} --embedded-deadline-ms "
            f"{base.deadline_ms}`; the settings of the Trainer "
            "section, with `hint-server --torch-threads 1` (its default backend, the embedded "
            f"Gemma 3 270M, on the other core), a fresh server per row, a deadline of "
            f"{base.deadline_ms} ms per hint request (a hint later than that is shown neutral, and "
            f"the server still finishes it into its cache).{status}",
            "\n".join(lines),
        ]
    )
    print(body)
    update_section(ROOT / "BENCHMARKS.md", "trainer-embedded", "Trainer, embedded model", body)


PRIMITIVE = {"abstraction": "primitive"}
"""Both pipelines ask for a primitive action, as the thesis's prompts did (the server's
default abstraction for Minigrid answers with instructions)."""


def thesis_pipeline_run(
    args: TrainArgs, openai_url: str, grammar: bool = False
) -> tuple[float, dict[str, Any]]:
    """``run_one`` with the thesis's pipeline as the hint source."""
    from rl_trainer.running import parts as train_module

    original = train_module.provider_for
    train_module.provider_for = lambda *_: ThesisPipeline(openai_url, grammar)
    try:
        return timed(replace(args, hints="random"), None)  # any local source; replaced
    finally:
        train_module.provider_for = original


def _put_at_top(path: Path, name: str, title: str, body: str) -> None:
    """A section right after the file's introduction (replaced in place when it exists)."""
    text = path.read_text()
    begin = f"<!-- {name}:begin -->"
    if begin not in text:
        intro, rest = text.split("\n\n<!--", 1)
        path.write_text(f"{intro}\n\n{begin}\n<!-- {name}:end -->\n\n<!--{rest}")
    update_section(path, name, title, body)


def load_note(loads: Sequence[str]) -> str:
    """Whether other work shared the cores (the benchmark itself keeps about 2 busy)."""
    if max(float(x.split(",")[0]) for x in loads) <= 3:
        return "Nothing else ran on the machine: the benchmark's own processes only."
    return (
        "Other work shared the 2 cores during this run: the ratios share its conditions, the "
        "absolute frames/s do not describe an idle machine."
    )


def load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"{one:.1f}, {five:.1f}, {fifteen:.1f}"


def plain(label: str, args: TrainArgs) -> Callable[[], Case]:
    """A run without a hint server: no hints, or the oracle."""

    def measure() -> Case:
        fps, summary = timed(args, None)
        return Case(label, fps, summary.get("hint_available"))

    return measure


def with_babyai_search(label: str, args: TrainArgs) -> Callable[[], Case]:
    """The oracle with BabyAI's own breadth-first search in the bot instead of ours
    (``rl_trainer.domains.minigrid.bot``; the same actions): what that search is worth, in
    the same rounds."""

    def measure() -> Case:
        from rl_trainer.domains.minigrid.bot import fast_bot_class

        bot = fast_bot_class()
        ours = vars(bot)["_breadth_first_search"]
        del bot._breadth_first_search
        try:
            return plain(label, args)()
        finally:
            bot._breadth_first_search = ours

    return measure


def round_cases(base: TrainArgs, mock_url: str, slow_url: str) -> list[Callable[[], Case]]:
    """The cases measured in rounds: no hints, the oracle, and the mock server's."""
    llm = replace(base, hints="llm", deadline_ms=1000)
    measures = [
        plain("no hints", replace(base, name="none")),
        plain("no hints, --vec subproc", replace(base, name="none-subproc", vec="subproc")),
        plain("oracle f=1", replace(base, hints="oracle", name="oracle")),
        with_babyai_search(
            "oracle f=1, BabyAI's own search", replace(base, hints="oracle", name="oracle-bfs")
        ),
        plain(
            "oracle f=1, --vec subproc",
            replace(base, hints="oracle", name="oracle-sub", vec="subproc"),
        ),
        # Hints that cost nothing to make: what the hint keys in the observation (and the
        # other episodes they lead to) cost by themselves, the floor of any hint source.
        plain("random f=1 (in process)", replace(base, hints="random", name="random1")),
        plain(
            "random f=5 (in process)",
            replace(base, hints="random", hint_every=5, name="random5"),
        ),
    ]
    for label, changes in (
        ("f=1", {"hint_every": 1}),
        ("f=5", {"hint_every": 5}),
        ("f=5, --cadence aligned", {"hint_every": 5, "cadence": "aligned"}),
        ("f=1, no near cache", {"hint_every": 1, "near_cache": 0}),
    ):
        args = replace(llm, **changes, name=f"server {label}")
        measures.append(WarmServer(f"server {label} (mock, warm caches)", args, mock_url))
    # A backend ten times slower than the deadline: the client rests it after three late
    # calls, so training should keep nearly the unhinted pace.
    slow = replace(base, hints="llm", deadline_ms=100, name="server-slow", near_cache=0)
    label = "server f=1, backend 10× slower than the 100 ms deadline"
    measures.append(lambda: server_case(label, *timed(slow, slow_url)))
    return measures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=16_384)
    parser.add_argument("--pipeline-frames", type=int, default=4096)
    parser.add_argument("--openai-latency-ms", type=float, default=50.0)
    parser.add_argument("--transport-calls", type=int, default=1000)
    parser.add_argument("--no-write", action="store_true", help="print only")
    parser.add_argument("--near-warm", action="store_true", help="only the near-cache cases")
    parser.add_argument(
        "--pipeline-only", action="store_true", help="only no hints and the pipeline cases"
    )
    parser.add_argument(
        "--rounds", type=int, default=3, help="runs of each case, interleaved (odd: a median)"
    )
    parser.add_argument("--embedded", action="store_true", help="only the embedded-model cases")
    parser.add_argument("--embedded-frames", type=int, default=50_000)
    parser.add_argument("--histories", type=int, nargs="+", default=[0, 4])
    parser.add_argument(
        "--embedded-deadline-ms",
        type=int,
        default=DEFAULT_DEADLINE_MS,  # a server of its own: no warm-up decides
        help="the trainer's deadline per hint request in the embedded cases",
    )
    cli = parser.parse_args()
    if cli.rounds < 1:
        parser.error("--rounds must be at least 1")
    out = Path(tempfile.mkdtemp(prefix="hintrl-bench-"))
    base = TrainArgs(
        frames=cli.frames,
        out=out,
        progress=False,
        plot=False,
        n_envs=8,
        hint_quality=False,
        eval_episodes=0,  # frames/s of training alone, as the committed figures are
        torch_threads=1,  # the hint server takes the other core
    )
    if cli.near_warm:
        near_warm_only(base)
        return
    if cli.embedded:
        embedded = replace(base, deadline_ms=cli.embedded_deadline_ms)
        embedded_only(embedded, cli.embedded_frames, cli.histories)
        return
    loads = [load()]
    cases: list[Case] = []

    def add(case: Case) -> None:
        cases.append(case)
        print(case, flush=True)

    timed(replace(base, frames=2048, name="warm-up"), None)  # imports, allocator, threads
    speeds: dict[str, float] = {}
    if cli.pipeline_only:
        cases += in_rounds([plain("no hints", replace(base, name="none"))], cli.rounds)
    else:
        with (
            local_hint_server(["--backend", "mock"]) as mock_url,
            local_hint_server(["--backend", "mock", "--mock-latency-ms", "1000"]) as slow_url,
        ):
            speeds.update(transports(mock_url, cli.transport_calls))
            print(speeds, flush=True)
            cases += in_rounds(round_cases(base, mock_url, slow_url), cli.rounds)
    loads.append(load())

    # The thesis's pipeline against hintrl, on the same (mock) model server, at f=5: once
    # each, since a cold cache is the point.
    calls = multiprocessing.get_context("spawn").Value("i", 0)
    port = free_port()
    mock = multiprocessing.get_context("spawn").Process(
        target=_openai_mock, args=(port, cli.openai_latency_ms, calls), daemon=True
    )
    mock.start()
    openai_url = f"http://127.0.0.1:{port}/v1"
    deadline = time.monotonic() + 30
    while True:
        try:
            http.client.HTTPConnection("127.0.0.1", port, timeout=1).connect()
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)
    pipeline = replace(
        base,
        frames=cli.pipeline_frames,
        hint_every=5,
        deadline_ms=1000,
        abstraction=MinigridAbstraction.primitive.value,  # the thesis's BabyAI pipeline
    )
    latency = f"{cli.openai_latency_ms:.0f} ms"
    try:
        before = calls.value
        fps, summary = thesis_pipeline_run(replace(pipeline, name="thesis"), openai_url)
        thesis = Case(
            f"thesis pipeline f=5 (one blocking call per env, {latency} model)",
            fps,
            summary["hint_available"],
            model_calls=calls.value - before,
            frames=pipeline.frames,
        )
        add(thesis)
        server_flags = ["--backend", "openai", "--openai-base-url", openai_url, "--model", "m"]

        def hintrl(url: str, label: str, **changes: Any) -> None:
            before = calls.value
            args = replace(pipeline, hints="llm", name=f"hintrl {label}", **changes)
            fps, summary = timed(args, url)
            label = f"hintrl f=5, same {latency} model, {label}"
            model_calls = calls.value - before
            add(server_case(label, fps, summary, model_calls=model_calls, frames=args.frames))

        with local_hint_server(server_flags) as url:
            hintrl(url, "cold cache")
            hintrl(url, "warm cache")
        with local_hint_server(server_flags) as url:  # a fresh server: its cache empty
            hintrl(url, "--cadence aligned, cold cache", cadence="aligned")
    finally:
        mock.terminate()
        mock.join()
    by_label = {c.label: c for c in cases}
    hintrl_cold = by_label[f"hintrl f=5, same {latency} model, cold cache"]
    hintrl_aligned = by_label[f"hintrl f=5, same {latency} model, --cadence aligned, cold cache"]
    loads.append(load())

    base_fps = cases[0].frames_per_s
    sub_fps = next(
        (c.frames_per_s for c in cases if c.label == "no hints, --vec subproc"), base_fps
    )
    lines = [
        "| case | frames | frames/s | lowest–highest | vs no hints | hint available | near "
        "hits | server cache hits | request p50 ms | model calls |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for c in cases:
        ratio = c.frames_per_s / (sub_fps if "subproc" in c.label else base_fps)
        cells = [
            "–" if c.spread is None else f"{c.spread[0]:,.0f}–{c.spread[1]:,.0f}",
            f"{ratio:.2f}",
            _cell(c.hint_available),
            _cell(c.near_hit_rate),
            _cell(c.server_hit_rate),
            _cell(c.client_p50_ms),
            "–" if c.model_calls is None else f"{c.model_calls:,}",
        ]
        lines.append(
            f"| {c.label} | {c.frames or cli.frames:,} | {c.frames_per_s:,.0f} | "
            + " | ".join(cells)
            + " |"
        )
    transport_line = (
        "Transports, one batch of 8 cached Minigrid states per call on the same server "
        f"(best of two rounds of {cli.transport_calls:,} calls): "
        + ", ".join(f"{name} {ms:.2f} ms" for name, ms in speeds.items())
        + ". The client uses http.client (kept alive, reopened when stale)."
    )
    flag = " --pipeline-only" if cli.pipeline_only else ""
    body = "\n\n".join(
        [
            machine(),
            f"Load average (1, 5, 15 min) at the start, after the rounds and at the end: "
            f"{'; '.join(loads)}. {load_note(loads)}",
            f"Command: `python benchmarks/trainer.py{flag} --rounds {cli.rounds} "
            f"--frames {cli.frames} --pipeline-frames "
            f"{cli.pipeline_frames} --openai-latency-ms {cli.openai_latency_ms:.0f}`; SB3 PPO, "
            "MultiInputPolicy with the Minigrid CNN, 8 envs (DummyVecEnv unless named), "
            "n_steps 128, 4 epochs, `--no-hint-quality`, one torch thread; the hint server "
            "is `hint-server` in its own process (one worker, in-process cache), reached "
            "over loopback. Every case but the pipeline's is run once per round, all cases in "
            "turn, for "
            f"{cli.rounds} rounds; a row is its median run, with the lowest and highest "
            "frames/s of its rounds (the machine's speed drifts by 10 to 20% between runs). "
            "A server case's client trains once untimed before its rounds, so its near "
            "cache is warm. The pipeline's rows are one run each. Subproc rows compare "
            "with the unhinted subproc row, the others with the unhinted row.",
            "\n".join(lines),
            transport_line if speeds else "",
            TARGETS,
        ]
    )
    print(body)
    speedup = hintrl_cold.frames_per_s / thesis.frames_per_s
    aligned = hintrl_aligned.frames_per_s / thesis.frames_per_s
    headline = (
        f"hintrl at f=5 trains **{speedup:.1f}× faster** than the thesis's pipeline (one "
        f"blocking completion call per env that is due, no batching, no cache) on the same "
        f"model server: {hintrl_cold.frames_per_s:,.0f} against {thesis.frames_per_s:,.0f} "
        f"frames/s, with {hintrl_cold.model_calls:,} model calls against "
        f"{thesis.model_calls:,} over the same {pipeline.frames:,} frames (hintrl's server "
        f"cache cold at the start: the gain is batching alone), and **{aligned:.1f}×** with "
        f"`--cadence aligned` ({hintrl_aligned.frames_per_s:,.0f} frames/s, "
        f"{hintrl_aligned.model_calls:,} model calls: every env asks at the same steps, one "
        "batch each). These are an upper bound: the model server is a mock "
        f"OpenAI-compatible server that answers every request at once, {latency} after it "
        "came, on unlimited threads; a real single-slot server answers one completion at "
        "a time, and hintrl's batch of due envs then waits in line as the thesis's calls "
        "do (measured on llama.cpp's server, with the student in front: \"Trainer, student "
        "against the thesis's pipeline on a real model server\"). PPO, 8 envs, GoToObj; "
        "details in the Trainer section."
    )
    print(headline)
    if not cli.no_write:
        if cli.pipeline_only:
            title = "Trainer, against the thesis's pipeline"
            update_section(ROOT / "BENCHMARKS.md", "trainer-pipeline", title, body)
        else:
            update_section(ROOT / "BENCHMARKS.md", "trainer", "Trainer", body)
        _put_at_top(ROOT / "BENCHMARKS.md", "headline", "Against the thesis's pipeline", headline)


if __name__ == "__main__":
    main()
