"""``rl-trainer sweep CONFIG.yaml``: a grid of env × method × seed, resumable and parallel.

The config names the shared settings (any ``TrainArgs`` field), the envs, the seeds and the
methods (each a label and the ``TrainArgs`` fields it changes). A run whose ``summary.json``
exists is skipped, so a stopped sweep goes on where it stopped. Runs go to several processes
at once; the LLM runs share one hint server (the config's ``server``, or a local one started
for the sweep).
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

import yaml

from rl_trainer import threads
from rl_trainer.train import (
    TrainArgs,
    hint_server_for,
    run_dir_for,
    run_one,
    starts_local_server,
)

_FIELDS = {f.name for f in fields(TrainArgs)}
_SWEEP_KEYS = {"envs", "seeds", "methods", "processes"}


class SweepConfigError(ValueError):
    pass


def _check(keys: set[str], where: str) -> None:
    unknown = keys - _FIELDS
    if unknown:
        raise SweepConfigError(f"{where}: unknown settings {sorted(unknown)}")


def load_runs(path: Path, **overrides: Any) -> tuple[list[tuple[TrainArgs, int]], int]:
    """Every (args, seed) of the grid, and how many processes to use.

    ``overrides`` (``TrainArgs`` fields) replace the config's shared settings.
    """
    config: dict[str, Any] = yaml.safe_load(path.read_text()) or {}
    shared = {k: v for k, v in config.items() if k not in _SWEEP_KEYS} | overrides
    _check(set(shared), str(path))
    if "out" in shared:
        shared["out"] = Path(shared["out"])
    base = replace(TrainArgs(), **shared, progress=False)
    methods = config.get("methods") or [{"name": "baseline", "hints": "none"}]
    runs = []
    for env in config.get("envs") or [base.env]:
        for method in methods:
            _check(set(method), f"{path}: method {method.get('name')}")
            args = replace(base, env=env, **method)
            for seed in config.get("seeds") or list(base.seeds):
                runs.append((replace(args, seeds=(int(seed),)), int(seed)))
    return runs, int(config.get("processes", 1))


def _run(args: TrainArgs, seed: int, server_url: str | None) -> str:
    return str(run_one(args, seed, server_url).run_dir)


def sweep(path: Path, **overrides: Any) -> list[Path]:
    runs, processes = load_runs(path, **overrides)
    todo = [(a, s) for a, s in runs if not (run_dir_for(a, s) / "summary.json").exists()]
    print(f"{len(runs)} runs, {len(runs) - len(todo)} done already, {len(todo)} to go")
    needs_server = [a for a, _ in todo if a.hints == "llm"]
    server_args = needs_server[0] if needs_server else TrainArgs()
    # Every run process and a local hint server share the cores: each takes its share.
    share = threads.share(min(processes, max(len(todo), 1)) + starts_local_server(server_args))
    todo = [
        (a if a.torch_threads is not None else replace(a, torch_threads=share), s) for a, s in todo
    ]
    with hint_server_for(server_args, torch_threads=share) as url:
        context = multiprocessing.get_context("spawn")  # torch and forked threads do not mix
        with concurrent.futures.ProcessPoolExecutor(processes, mp_context=context) as pool:
            futures = [pool.submit(_run, a, s, url if a.hints == "llm" else None) for a, s in todo]
            done = []
            for future in concurrent.futures.as_completed(futures):
                done.append(Path(future.result()))
                print(f"[{len(done)}/{len(todo)}] {done[-1]}")
    return [run_dir_for(a, s) for a, s in runs]
