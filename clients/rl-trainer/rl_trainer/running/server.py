"""The hint server of a train call or a sweep: the one named (``--server``), or a local one
started for it, warmed up so that the runs' deadline is 3x its first batch's latency."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from hintrl_schemas.base import MAX_DEADLINE_MS
from rl_trainer.core.local_server import local_hint_server, local_server_args
from rl_trainer.core.warm_up import WarmUp, choose_deadline_ms, warm_up
from rl_trainer.domains.base import wire_request
from rl_trainer.resolution import domain_of
from rl_trainer.running.parts import make_vec_env
from rl_trainer.running.settings import (
    ServerURLs,
    prompt_options,
    server_urls,
    starts_local_server,
)
from rl_trainer.train import TrainArgs


@dataclass(frozen=True)
class HintServer:
    """Where a train call's or a sweep's LLM hints come from: the URL(s), and the warm-up of
    the local server started for them (None for a server named by ``--server``)."""

    urls: ServerURLs
    warm: WarmUp | None = None

    def settle(self, args: TrainArgs) -> TrainArgs:
        """``args`` with the deadline the warm-up chose, unless they give one."""
        if self.warm is None or args.deadline_ms is not None:
            return args
        return replace(args, deadline_ms=self.warm.deadline_ms)


@contextlib.contextmanager
def hint_server(
    args: TrainArgs,
    *,
    torch_threads: int | None = None,
    quiet: bool = False,
    student_dir: Path | None = None,
) -> Iterator[HintServer | None]:
    """The hint server of the runs ``args`` stands for (None without LLM hints): the named
    one, or a local one for this block (its student saved in ``student_dir``), warmed up
    with ``args``'s first batch (its latency printed unless ``quiet``)."""
    with hint_server_for(args, torch_threads=torch_threads, student_dir=student_dir) as urls:
        if urls is None:
            yield None
        elif not starts_local_server(args):
            yield HintServer(urls)
        else:
            assert isinstance(urls, str)
            warm = warmed_up(args, urls)
            if not quiet:
                print(warm.describe(), file=sys.stderr)
            yield HintServer(urls, warm)


@contextlib.contextmanager
def hint_server_for(
    args: TrainArgs, *, torch_threads: int | None = None, student_dir: Path | None = None
) -> Iterator[ServerURLs]:
    """The URL(s) LLM hints come from: the given ones, or a local server for this block,
    with ``torch_threads`` (its share of the cores) when given; no warm-up."""
    if args.hints != "llm":
        yield None
    elif server_urls(args):
        urls = server_urls(args)
        yield urls[0] if len(urls) == 1 else urls
    else:
        flags = local_server_args(
            args.backend,
            torch_threads,
            args.adapter,
            student=args.student,
            student_min_confidence=args.student_min_confidence,
            student_dir=student_dir,
        )
        with local_hint_server(flags) as url:
            yield url


def server_per_run(args: TrainArgs) -> bool:
    """Whether each run starts a local server of its own: one with a student, so that the
    student learns from that run alone (not from the other seeds' or methods') and is saved
    in the run's folder, where a resumed run takes it up."""
    return args.student and starts_local_server(args)


def warm_up_requests(args: TrainArgs) -> list[dict[str, Any]]:
    """The run's first hint batch: its first seed's first state in each of its envs."""
    domain = domain_of(args)
    venv = make_vec_env(replace(args, vec="dummy"), args.seeds[0], oracle=False)
    try:
        obs = venv.reset()
        infos = venv.reset_infos
    finally:
        venv.close()
    batch = {k: np.asarray(v) for k, v in obs.items()}
    return [
        wire_request(
            domain.name,
            domain.state_of(batch, i),
            domain.goal_of(infos[i]),
            options=prompt_options(args),
            deadline_ms=MAX_DEADLINE_MS,
        )
        for i in range(args.n_envs)
    ]


def warmed_up(args: TrainArgs, url: str) -> WarmUp:
    """The warm-up batch sent to the server at ``url``, with the deadline it sets (unless
    ``args`` give one)."""
    requests = warm_up_requests(args)
    latency = warm_up(url, requests, api_key=args.api_key)
    given = args.deadline_ms is not None
    deadline = args.deadline_ms if args.deadline_ms is not None else choose_deadline_ms(latency)
    return WarmUp(len(requests), latency, deadline, given)
