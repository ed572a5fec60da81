"""Deal-or-No-Deal with the embedded model: how long scoring every legal answer takes.

The transformers backend answers by scoring each allowed answer after the prompt (the static
prefix's KV cache computed once and reused). A DoND state allows up to 40 answers (36
proposals within the counts, then INSIST, AGREE, DISAGREE, END), each a JSON line of about
20 tokens. Times one request at a time over states with the most candidates, then all of
them in one batch, after an untimed first call that fills the prefix's cache. Prints a table
and writes it into BENCHMARKS.md.

    python benchmarks/dond_scoring.py
"""

from __future__ import annotations

import argparse
import asyncio
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks.report import machine, update_section  # noqa: E402
from hint_server.backends.base import BackendRequest  # noqa: E402
from hint_server.backends.transformers import TransformersBackend  # noqa: E402
from hint_server.domains.dond import read_answer  # noqa: E402
from hint_server.prompts import render  # noqa: E402
from hint_server.settings import Settings  # noqa: E402
from hintrl_schemas import DOMAINS  # noqa: E402
from hintrl_schemas.domains.dond import DondHintRequest  # noqa: E402

_OFFER: dict[str, Any] = {"partner_last_act": "PROPOSE", "partner_offer": [1, 1, 1]}
STATES: list[dict[str, Any]] = [
    {"counts": [3, 2, 2], "my_values": [2, 1, 1], **_OFFER, "my_last_offer": [3, 0, 0]},
    {"counts": [2, 2, 3], "my_values": [1, 1, 2], **_OFFER, "my_last_offer": [0, 0, 3]},
    {"counts": [2, 3, 2], "my_values": [2, 0, 3], **_OFFER, "my_last_offer": [2, 0, 1]},
    {"counts": [3, 2, 2], "my_values": [0, 3, 2], **_OFFER, "my_last_offer": [0, 2, 1]},
    {"counts": [2, 2, 2], "my_values": [2, 2, 1]},
    {"counts": [1, 2, 3], "my_values": [4, 0, 2], **_OFFER},
]


async def measure() -> list[str]:
    spec = DOMAINS["dond"]
    backend = TransformersBackend(cache_dir=Settings().model_cache_dir)
    await backend.start()
    models = [
        DondHintRequest.model_validate({"domain": "dond", "state": {**s, "turns_remaining": 7}})
        for s in STATES
    ]
    sizes = [len(render(spec, m).allowed_answers) for m in models]
    requests = [BackendRequest(m, spec, render(spec, m)) for m in models]
    await backend.propose(requests[:1])  # untimed: first-call costs and the prefix's cache
    rows, single = [], []
    for item, model, size in zip(requests, models, sizes, strict=True):
        started = time.perf_counter()
        (answer,) = await backend.propose([item])
        seconds = time.perf_counter() - started
        single.append(seconds)
        legal = read_answer(model.state.negotiation(), answer.text) is not None
        top = max((answer.distribution or {}).values(), default=0.0)
        rows.append(
            f"| 1 | {size} | {seconds:.2f} s | `{answer.text}` "
            f"| {top:.2f} | {'yes' if legal else 'no'} |"
        )
    started = time.perf_counter()
    answers = await backend.propose(requests)
    batch_s = time.perf_counter() - started
    n = sum(sizes)
    rows.append(
        f"| {len(requests)} | {n} | {batch_s:.2f} s ({batch_s / len(requests):.2f} s a hint) "
        f"| {len(answers)} answers | — | — |"
    )
    await backend.close()
    header = [
        "| requests | candidates | time | answer (the best-scored candidate) | its probability "
        "| legal |",
        "|---|---|---|---|---|---|",
    ]
    summary = (
        f"One request at a time: median {statistics.median(single):.2f} s for up to "
        f"{max(sizes)} candidates. "
        f"Load average while measuring: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores "
        "(other work shared them)."
    )
    return [summary, "", *header, *rows]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args()
    lines = asyncio.run(measure())
    body = "\n".join(
        [
            "The embedded Gemma 3 270M (transformers backend, CPU, float32) scoring every legal "
            "answer of a DoND state, the static prefix's KV cache reused. Every answer is a "
            "legal act by construction: the candidates are the legal actions.",
            "",
            *lines,
            "",
            machine(),
            "Command: `python benchmarks/dond_scoring.py`.",
        ]
    )
    print(body)
    if not args.no_write:
        update_section(
            ROOT / "BENCHMARKS.md", "dond-scoring", "Deal-or-No-Deal: the embedded model", body
        )


if __name__ == "__main__":
    main()
