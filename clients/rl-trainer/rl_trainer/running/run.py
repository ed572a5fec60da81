"""One run, built once from its settings and a seed (``Run``): its folder and recorded
config, its resumption, its hint source, envs and wrapper, its model, evaluation and
callbacks, its checkpoints, its training and its summary. ``train`` (``rl-trainer train``),
the sweeps (local and Ray), the benchmarks and the examples all build their runs here, so
that a run is the same whichever started it.
"""

from __future__ import annotations

import contextlib
import json
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rl_trainer.core.client import ClientStats
from rl_trainer.core.hint_sources import ServerHints
from rl_trainer.core.saved_states import STAGES, STATES_FILE, SavedState, states_jsonl
from rl_trainer.core.schedule import HintSchedule, sb3_policy_entropy
from rl_trainer.core.warm_up import WarmUp
from rl_trainer.resolution import resolved
from rl_trainer.running import checkpoints, parts, threads
from rl_trainer.running.atomic import save_atomically
from rl_trainer.running.runlog import EpisodeLog, packed_log
from rl_trainer.running.server import HintServer, hint_server, server_per_run
from rl_trainer.running.settings import (
    POLICY_FILE,
    ServerURLs,
    default_settings,
    finished_run,
    run_config,
    run_dir_for,
    starts_local_server,
)
from rl_trainer.train import TrainArgs

if TYPE_CHECKING:
    from rl_trainer.core.wrappers import HintObservation


@dataclass(frozen=True)
class RunResult:
    run_dir: Path
    summary: dict[str, Any] = field(default_factory=dict)
    wall_s: float | None = None
    """The run's wall time, from its envs' creation to its summary."""
    client: ClientStats | None = None
    """The hint client's counts (LLM runs), for the run's printed summary."""
    warm_up: WarmUp | None = None
    """The local server's warm-up batch, when the run started one."""


STUDENT_DIR = "student"
"""Where, in a run's folder, the student of the run's own local server is saved."""


class Run:
    """The run of ``args`` with ``seed``, its hints (LLM runs) from ``server``: a
    ``HintServer`` (a local one brings its warm-up's deadline), or plain URL(s); a run with
    a local server's student starts a server of its own (``server_per_run``) and needs none.

    Made, it has its settings resolved (the deadline from the warm-up, torch's threads),
    its folder and its config; ``train`` checks what the folder holds (``--resume``), builds
    the parts, trains and writes the summary."""

    def __init__(self, args: TrainArgs, seed: int, server: HintServer | ServerURLs = None) -> None:
        self.server = (
            server if isinstance(server, HintServer) or server is None else HintServer(server)
        )
        args = resolved(args)
        if self.server is not None:
            args = self.server.settle(args)
        torch_threads = threads.STANDALONE if args.torch_threads is None else args.torch_threads
        self.args = replace(args, torch_threads=torch_threads)
        self.seed = seed
        self.run_dir = run_dir_for(self.args, seed)
        self.config = run_config(self.args, seed)

    @property
    def warm_up(self) -> WarmUp | None:
        return None if self.server is None else self.server.warm

    def train(self) -> RunResult:
        args, run_dir = self.args, self.run_dir
        threads.use_threads(args.torch_threads or 0)  # before any model exists
        run_dir.mkdir(parents=True, exist_ok=True)
        resume_from: checkpoints.Checkpoint | None = None
        if args.resume:
            finished, how = finished_run(run_dir, self.config)
            if finished is not None:  # a finished run: nothing to train, nothing to lose
                print(f"{run_dir}: finished already, nothing to resume{how}", file=sys.stderr)
                return RunResult(run_dir, finished, 0.0, None, self.warm_up)
            resume_from, how = checkpoints.resumable(run_dir, self.config, default_settings())
            print(f"{run_dir}: {how}", file=sys.stderr)
        # A summary (and a compressed log) means a finished run: without --resume, as asked,
        # this run replaces it, and a stale log left beside the new one would be read first.
        (run_dir / "summary.json").unlink(missing_ok=True)
        packed_log(run_dir / "episodes.csv").unlink(missing_ok=True)
        if resume_from is None:
            # An earlier run's must not mix in; kept aside, not deleted.
            checkpoints.set_aside(run_dir)
            (run_dir / STATES_FILE).unlink(missing_ok=True)  # this run writes its own, if any
        started = time.perf_counter()
        with self.own_server():  # before the config: its warm-up sets the deadline
            (run_dir / "config.json").write_text(json.dumps(self.config, indent=2) + "\n")
            summary, client = self._trained(resume_from)
        (run_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        checkpoints.clear(run_dir / checkpoints.FOLDER)  # a finished run resumes as finished
        if args.plot:
            from rl_trainer.reporting.report import plot_run

            plot_run(run_dir)
        wall_s = time.perf_counter() - started
        return RunResult(run_dir, summary, wall_s, client, self.warm_up)

    @contextlib.contextmanager
    def own_server(self) -> Iterator[None]:
        """The run's own local server for this block, when it needs one (a student's,
        saved in the run's folder and taken up from there on resume); else nothing."""
        if not server_per_run(self.args):
            yield
            return
        # The run and its server compute at the same time: alone, the server takes half the
        # cores (as train's shared one does); in a sweep, the run's share.
        alone = self.args.torch_threads == threads.STANDALONE
        share = threads.share(2) if alone else self.args.torch_threads
        student_dir = self.run_dir / STUDENT_DIR
        with hint_server(self.args, torch_threads=share, student_dir=student_dir) as server:
            before = self.server
            self.server = server
            if server is not None and before is None:
                self.args = server.settle(self.args)
                self.config = run_config(self.args, self.seed)
            try:
                yield
            finally:
                self.server = before

    def _trained(
        self, resume_from: checkpoints.Checkpoint | None
    ) -> tuple[dict[str, Any], ClientStats | None]:
        from stable_baselines3.common.vec_env import VecMonitor

        from rl_trainer.algos.models import build_model
        from rl_trainer.reporting.summary import run_summary
        from rl_trainer.running.learn import learn

        args, seed, run_dir = self.args, self.seed, self.run_dir
        provider = parts.provider_for(args, seed, None if self.server is None else self.server.urls)
        oracle = provider is not None and (provider.needs_oracle or args.hint_quality)
        oracle = oracle or args.save_states > 0
        # Only the count and the saved states need it: a sample of the episodes
        # (rl_trainer.core.hint_quality).
        all_episodes = provider is not None and provider.needs_oracle
        sample = 1.0 if all_episodes else args.hint_quality_sample
        venv = parts.make_vec_env(args, seed, oracle=oracle, oracle_sample=sample)
        sampler = parts.state_sample(args, venv, seed)
        venv = venv if sampler is None else sampler
        schedule = parts.schedule_for(args, seed)
        hinted = None if provider is None else parts.hinted(args, venv, provider, schedule)
        venv = VecMonitor(venv if hinted is None else hinted)
        keep = None if resume_from is None else resume_from.episodes
        episodes = EpisodeLog(run_dir / "episodes.csv", keep=keep)
        resumed = [] if resume_from is None else [*resume_from.resumed_from, resume_from.frames]
        try:
            model = build_model(args, venv, seed, run_dir / "tb")
            if resume_from is not None:
                model = checkpoints.restored_model(model, resume_from, venv)
            if hinted is not None and schedule.needs_policy:
                schedule.set_policy(sb3_policy_entropy(model))
            evaluation = parts.evaluation_for(args, model)
            stateful = {
                k: v
                for k, v in {
                    "hints": hinted,
                    "provider": provider,
                    "evaluation": evaluation,
                    "states": sampler,
                }.items()
                if isinstance(v, checkpoints.Stateful)
            }
            every = checkpoints.every_for(args.checkpoint_every, args.frames)
            run = checkpoints.RunCheckpoints(
                run_dir, every, episodes, stateful, self.config, resumed
            )
            if resume_from is not None:
                run.restore(resume_from, venv, seed)
                if sampler is not None:
                    sampler.start_at(resume_from.frames)
            callbacks = self._callbacks(evaluation, hinted, schedule)
            learn(
                model, args, episodes, run_dir, callbacks, run, None if hinted is None else schedule
            )
            from rl_trainer.algos.masked_dqn import MaskedDQN

            if isinstance(model, MaskedDQN):  # its greedy policy: a reference for hint-eval
                model.save(run_dir / POLICY_FILE)
            if sampler is not None:
                write_states(run_dir / STATES_FILE, sampler.states())
        finally:
            episodes.close()
            venv.close()
        client = provider.client.stats if isinstance(provider, ServerHints) else None
        summary = run_summary(
            args,
            run_dir=run_dir,
            config=self.config,
            resumed=resumed,
            episodes=episodes,
            model=model,
            evaluation=evaluation,
            hinted=hinted,
            schedule=schedule,
            provider=provider,
        )
        if sampler is not None:
            summary["saved_states"] = {
                "file": STATES_FILE,
                "saved": len(sampler.states()),
                "offered": dict(zip(STAGES, sampler.reservoirs.seen, strict=True)),
            }
        return summary, client

    def _callbacks(
        self, evaluation: Any, hinted: HintObservation | None, schedule: HintSchedule
    ) -> list[Any]:
        """The run's own callbacks beside the episode log and checkpoints (``learn``'s)."""
        callbacks: list[Any] = [] if evaluation is None else [evaluation]
        if hinted is not None and schedule.config.withdraw is not None:
            from rl_trainer.algos.callbacks import HintProgress

            callbacks.append(HintProgress(schedule, self.args.frames))
        return callbacks


def write_states(path: Path, states: list[SavedState]) -> None:
    """The saved states as JSON Lines, in one step (a run killed while writing leaves the
    earlier file or none, never part of one)."""
    lines = states_jsonl(states)
    save_atomically(path, lambda tmp: tmp.write_text(lines))


def run_one(args: TrainArgs, seed: int, server: HintServer | ServerURLs = None) -> RunResult:
    """``Run(args, seed, server).train()``."""
    return Run(args, seed, server).train()


def train(args: TrainArgs) -> list[RunResult]:
    """``rl-trainer train``: a run per seed, sharing one hint server (a local one, started
    and warmed up here, computes beside the trainer and so takes half the cores)."""
    args = resolved(args)
    processes = 2 if starts_local_server(args) else 1
    if args.torch_threads is None:
        args = replace(args, torch_threads=threads.STANDALONE)
    if server_per_run(args):  # each seed's student learns from its own run alone
        return [Run(args, seed).train() for seed in args.seeds]
    with hint_server(args, torch_threads=threads.share(processes)) as server:
        return [Run(args, seed, server).train() for seed in args.seeds]
