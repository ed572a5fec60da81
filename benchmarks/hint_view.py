"""The full grid's cost: hints/s at batch 8 for the agent's view against the full grid.

One local hint server (the embedded model, with the tuned adapter ``models/minigrid-relative``
unless ``--no-adapter``) answers the same bot states of BabyAI-PickupLoc and GoToObj, seeds
that no other measurement asks (300, 301, ...), once as the view shows them and once as the
full grid does (``rl-trainer --hint-view full``), in interleaved batches of 8: a batch of
views, then the same states as grids, the order swapped every round, so that a load that
comes and goes on this shared machine falls on both alike. Every request is a cache miss
(each state and view is asked once). It reports each view's hints/s (hints over the wall
time of its POSTs), the median batch, the mean prompt tokens (``POST /v1/prompt``) and the
ratio of the grid's time per hint to the view's (the target: at most 1.5).

    python benchmarks/hint_view.py [--states 48] [--encoding relative] [--abstraction primitive]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import httpx

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from rl_trainer.core.local_server import local_hint_server, local_server_args  # noqa: E402
from rl_trainer.domains.minigrid import Observation  # noqa: E402
from rl_trainer.domains.minigrid.evaluate import bot_visits  # noqa: E402

ADAPTER = ROOT / "models" / "minigrid-relative"
ENVS = ("BabyAI-PickupLoc-v0", "BabyAI-GoToObj-v0")
VIEWS: tuple[Observation, ...] = ("view", "full")
BATCH = 8
DEADLINE_MS = 60_000
"""hint-eval's own: generous, as the wire allows (a timeout would only lose a hint)."""


def pools(n: int, options: dict[str, str]) -> dict[str, list[dict[str, Any]]]:
    """``n`` bot states (as many of each env), each as the view and as the full grid."""
    out: dict[str, list[dict[str, Any]]] = {v: [] for v in VIEWS}
    per_env = n // len(ENVS)
    for env_id in ENVS:
        visits = bot_visits(env_id, range(300, 300 + per_env), max_states=8, history=4)
        for visit in visits[:per_env]:
            for view in VIEWS:
                request = {**visit.request_as(view), "options": options}
                out[view].append({**request, "deadline_ms": DEADLINE_MS})
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--states", type=int, default=48, help="bot states (both views each)")
    parser.add_argument("--encoding", default="relative")
    parser.add_argument("--abstraction", default="primitive", help="the adapter's own")
    parser.add_argument("--no-adapter", action="store_true", help="the base model")
    parser.add_argument("--backend", default=None, help="the server's; unset: the embedded model")
    parser.add_argument("--threads", type=int, default=None, help="the server's torch threads")
    args = parser.parse_args()
    options = {"encoding": args.encoding, "prompting": "zero_shot", "abstraction": args.abstraction}
    requests = pools(args.states, options)
    adapter = None if args.no_adapter else ADAPTER
    wall: dict[str, list[float]] = {v: [] for v in VIEWS}
    tokens: dict[str, list[int | None]] = {v: [] for v in VIEWS}
    with (
        local_hint_server(local_server_args(args.backend, args.threads, adapter)) as url,
        httpx.Client(base_url=url, timeout=600) as client,
    ):
        first = client.post("/v1/prompt", json=requests["view"][0])
        first.raise_for_status()
        model_id = first.json()["model_id"]
        for view in VIEWS:
            for request in requests[view]:
                tokens[view].append(client.post("/v1/prompt", json=request).json()["prompt_tokens"])
        for round_, start in enumerate(range(0, len(requests["view"]), BATCH)):
            order = VIEWS if round_ % 2 == 0 else VIEWS[::-1]
            for view in order:
                batch = requests[view][start : start + BATCH]
                began = time.perf_counter()
                response = client.post("/v1/hints", json={"requests": batch})
                wall[view].append(time.perf_counter() - began)
                response.raise_for_status()
                hints = response.json()["hints"]
                assert all(h["available"] and h["source"] != "cache" for h in hints), hints
    per_hint = {v: sum(wall[v]) / len(requests[v]) for v in VIEWS}
    print(f"Model `{model_id}`, {options}, {len(requests['view'])} states, batch {BATCH}.\n")
    print("| view | states | hints/s | median batch s | s per hint | prompt tokens |")
    print("|---|---:|---:|---:|---:|---:|")
    for view in VIEWS:
        print(
            f"| {view} | {len(requests[view])} | {1 / per_hint[view]:.2f} | "
            f"{statistics.median(wall[view]):.2f} | {per_hint[view]:.3f} | "
            f"{_mean(tokens[view])} |"
        )
    print(f"\nfull / view, time per hint: {per_hint['full'] / per_hint['view']:.2f}")


def _mean(values: list[int | None]) -> str:
    known = [v for v in values if v is not None]  # the mock has no tokenizer
    return f"{statistics.mean(known):.0f}" if known else "—"


if __name__ == "__main__":
    main()
