"""A sweep's runs as Ray tasks (``rl-trainer sweep CONFIG --ray [ADDRESS]``).

Each run is one task asking for as many CPUs as its torch threads (``--torch-threads``; one
when unset), so Ray packs a machine's cores without oversubscribing them, as the local pool's
share does. A task trains into a scratch folder on whichever node runs it and returns the
run folder's files; the driver writes them under the sweep's ``out``, so the results of a
cluster land in one place and the resumable skip (a ``summary.json`` there) works as for a
local sweep. LLM runs use the config's ``server`` (every node must reach it); without one the
driver starts a local hint server, which only tasks on the driver's machine can reach.

Ray is the optional extra ``ray`` (``pip install 'hintrl[ray]'``); it is imported here only.
"""

from __future__ import annotations

import json
import logging
import tempfile
from dataclasses import replace
from pathlib import Path
from typing import Any

from rl_trainer.running.run import Run
from rl_trainer.running.runlog import packed_log
from rl_trainer.running.server import HintServer, hint_server, server_per_run
from rl_trainer.running.settings import run_dir_for
from rl_trainer.train import TrainArgs

log = logging.getLogger(__name__)

GridRun = tuple[TrainArgs, int]
"""One run of a grid: its settings and its seed."""
MAX_RETURNED_BYTES = 64 * 1024 * 1024
"""A run's files come back through Ray's object store; TensorBoard logs past this stay behind."""


def cpus_for(args: TrainArgs) -> int:
    """The CPUs Ray reserves for a run: its torch threads (0, torch's own default, and
    unset both take one: Ray cannot know how many cores a node has before placing)."""
    return max(1, args.torch_threads or 1)


def run_task(args: TrainArgs, seed: int, server: HintServer | None) -> dict[str, bytes]:
    """One run in a scratch folder; its files by path relative to the run folder."""
    with tempfile.TemporaryDirectory(prefix="hintrl-ray-") as scratch:
        local = replace(args, out=Path(scratch))
        run_dir = Run(local, seed, server).train().run_dir
        files: dict[str, bytes] = {}
        total = 0
        # The small text first (summary, episodes, config), so a cap drops only logs.
        for path in sorted(p for p in run_dir.rglob("*") if p.is_file()):
            size = path.stat().st_size
            if total + size > MAX_RETURNED_BYTES and path.suffix not in (".json", ".csv"):
                continue
            files[str(path.relative_to(run_dir))] = path.read_bytes()
            total += size
        return files


def gather(args: TrainArgs, seed: int, files: dict[str, bytes]) -> Path:
    """Writes a finished task's files where the local sweep would have put the run;
    ``summary.json`` last, so an interrupted write is not mistaken for a finished run."""
    run_dir = run_dir_for(args, seed)
    packed_log(run_dir / "episodes.csv").unlink(missing_ok=True)  # an earlier run's
    ordered = sorted(files, key=lambda name: name == "summary.json")
    for name in ordered:
        target = run_dir / name
        target.parent.mkdir(parents=True, exist_ok=True)
        data = files[name]
        if name == "config.json":  # it names the task's scratch folder; say where it is now
            config = json.loads(data)
            config["out"] = str(args.out)
            data = (json.dumps(config, indent=2) + "\n").encode()
        target.write_bytes(data)
    return run_dir


def run_on_ray(todo: list[GridRun], *, address: str | None = None, **init: Any) -> dict[Path, str]:
    """Runs ``todo`` as Ray tasks and gathers each under its ``out``; the failures by run.

    ``address``: a running cluster (``ray://…`` or ``auto``); unset starts a local Ray, or
    joins the one this process already started (``ray.init`` in a test). ``init`` goes to
    ``ray.init`` (e.g. ``num_cpus``).
    """
    try:
        import ray
    except ImportError as error:
        raise RuntimeError("--ray needs Ray: pip install 'hintrl[ray]'") from error

    if not todo:  # nothing to run: no cluster to join
        return {}
    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, log_to_driver=True, **init)
    server_args = next((a for a, _ in todo if a.hints == "llm"), TrainArgs())
    if server_per_run(server_args):  # each task starts its run's own, on its node
        server_args = TrainArgs()
    remote = ray.remote(run_task)
    failures: dict[Path, str] = {}
    with hint_server(server_args) as server:
        pending = {
            remote.options(num_cpus=cpus_for(a)).remote(
                replace(a, torch_threads=cpus_for(a)), s, server if a.hints == "llm" else None
            ): (a, s)
            for a, s in todo
        }
        done = 0
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            args, seed = pending.pop(ready[0])
            done += 1
            try:
                run_dir = gather(args, seed, ray.get(ready[0]))
                print(f"[{done}/{len(todo)}] {run_dir}", flush=True)
            except Exception as error:  # ray.exceptions.RayTaskError wraps the run's error
                failures[run_dir_for(args, seed)] = repr(error)
                print(f"[{done}/{len(todo)}] FAILED {run_dir_for(args, seed)}: {error}")
    return failures
