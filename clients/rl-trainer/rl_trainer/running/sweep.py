"""``rl-trainer sweep CONFIG.yaml``: a grid of env × method × seed, resumable and parallel.

The config names the shared settings (any ``TrainArgs`` field), the envs, the seeds and the
methods (each a label and the ``TrainArgs`` fields it changes; a method may name its own
``envs``, a subset of the grid's, where it belongs to some envs only). ``envs`` is a list
of env ids, or a mapping of env id to the settings of that env alone (a budget of frames
per env, say); a method's own settings come last. A run whose ``summary.json`` is of the
same settings (all but those that change only how it runs or reports, as for ``--resume``)
is skipped, so a stopped sweep goes on where it stopped; a run stopped half-way resumes from
its last checkpoint (``--resume``, on unless the config sets ``resume: false``). A run whose
folder holds results of other settings (a method edited under the same ``name``, another
budget) is refused and its folder left as it is: move it, name the method apart, or set
``resume: false`` to train over it. Runs go to
several processes at once, or with ``--ray`` to Ray tasks (``rl_trainer.running.ray_sweep``); the
LLM runs share one hint server (the config's ``server``, or a local one started for the
sweep). Every env and method runs its first seed before any runs its second. A run that
fails is reported and does not stop the others: the sweep raises ``SweepFailed`` once the
rest are done, and a rerun retries only what is missing.
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import traceback
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

import yaml

from rl_trainer.core.saved_states import STATES_FILE
from rl_trainer.running import checkpoints, threads
from rl_trainer.running.run import Run
from rl_trainer.running.server import HintServer, hint_server, server_per_run
from rl_trainer.running.settings import (
    finished_run,
    run_config,
    run_dir_for,
    starts_local_server,
)
from rl_trainer.train import TrainArgs

_FIELDS = {f.name for f in fields(TrainArgs)}
_SWEEP_KEYS = {"envs", "seeds", "methods", "processes"}
_METHOD_KEYS = frozenset({"envs"})
"""Keys a method may have beyond ``TrainArgs`` fields."""

GridRun = tuple[TrainArgs, int]
"""One run of a grid: its settings and its seed."""


class SweepConfigError(ValueError):
    pass


class SweepFailed(RuntimeError):
    """Some runs raised; the others finished and were kept."""

    def __init__(self, failures: dict[Path, str]) -> None:
        self.failures = failures
        lines = "\n".join(f"{run}: {error}" for run, error in failures.items())
        super().__init__(f"{len(failures)} run(s) failed:\n{lines}")


def _check(keys: set[str], where: str, extra: frozenset[str] = frozenset()) -> None:
    unknown = keys - _FIELDS - extra
    if unknown:
        raise SweepConfigError(f"{where}: unknown settings {sorted(unknown)}")


_PATH_FIELDS = ("out", "adapter")


def _with_paths(settings: dict[str, Any]) -> dict[str, Any]:
    """YAML's strings as the ``Path`` of the ``TrainArgs`` fields that are paths."""
    return {k: Path(v) if k in _PATH_FIELDS and v is not None else v for k, v in settings.items()}


def load_runs(path: Path, **overrides: Any) -> tuple[list[GridRun], int]:
    """Every (args, seed) of the grid, and how many processes to use.

    ``overrides`` (``TrainArgs`` fields) replace the config's shared settings.
    """
    config: dict[str, Any] = yaml.safe_load(path.read_text()) or {}
    shared = {k: v for k, v in config.items() if k not in _SWEEP_KEYS} | overrides
    _check(set(shared), str(path))
    shared = _with_paths(shared)
    # A half-finished run goes on from its last checkpoint (it starts afresh without one).
    resumed: dict[str, Any] = {"resume": True} | shared
    base = replace(TrainArgs(), **resumed, progress=False)
    methods = config.get("methods") or [{"name": "baseline", "hints": "none"}]
    envs = config.get("envs") or [base.env]
    # None (no envs named): the domain's default env, resolved by the trainer.
    per_env: dict[str | None, dict[str, Any]] = (
        {e: dict(v or {}) for e, v in envs.items()}
        if isinstance(envs, dict)
        else {e: {} for e in envs}
    )
    for env, settings in per_env.items():
        _check(set(settings), f"{path}: env {env}")
        grid_keys = set(settings) & {"env", "seeds"}
        if grid_keys:
            raise SweepConfigError(f"{path}: env {env}: {sorted(grid_keys)} belong to the grid")
        per_env[env] = _with_paths(settings)
    runs = []
    for env, env_settings in per_env.items():
        for method in methods:
            where = f"{path}: method {method.get('name')}"
            _check(set(method), where, _METHOD_KEYS)
            only = method.get("envs")
            if only is not None and not set(only) <= set(envs):
                raise SweepConfigError(
                    f"{where}: envs {sorted(set(only) - set(envs))} not in the grid"
                )
            if only is not None and env not in only:
                continue
            own = _with_paths({k: v for k, v in method.items() if k not in _METHOD_KEYS})
            settings = env_settings | own
            args = replace(base, env=env, **settings)
            for seed in config.get("seeds") or list(base.seeds):
                runs.append((replace(args, seeds=(int(seed),)), int(seed)))
    _one_hint_server(runs, path)
    return runs, int(config.get("processes", 1))


_SERVER_FIELDS = ("server", "backend", "adapter", "student", "student_min_confidence")
"""The settings that say which hint server answers (and how: a server's student answers all
its clients): one per sweep."""


def _one_hint_server(runs: list[GridRun], path: Path) -> None:
    """A sweep's LLM runs share one hint server, so they must agree on which it is: a
    method with its own backend, adapter or student would otherwise be answered by
    another's."""
    servers = {
        tuple(str(getattr(a, f)) for f in _SERVER_FIELDS) for a, _ in runs if a.hints == "llm"
    }
    if len(servers) > 1:
        raise SweepConfigError(
            f"{path}: the LLM methods name different hint servers ({', '.join(_SERVER_FIELDS)}: "
            f"{sorted(servers)}); a sweep shares one, so put them in separate configs"
        )


def finished(args: TrainArgs, seed: int) -> bool:
    """The run finished with these settings, by the notion ``--resume`` uses
    (``train.finished_run``): its ``summary.json`` is of the same settings but those that
    change only how it runs or reports (``checkpoints.RESUME_NEUTRAL``). A folder whose
    results are of other settings is not finished: ``conflict`` says why."""
    return conflict(args, seed) is None and finished_run(*_where(args, seed))[0] is not None


def conflict(args: TrainArgs, seed: int) -> str | None:
    """Why the run's folder holds results this run would replace (other settings, or an
    older summary of another budget that records none), or None."""
    try:
        finished_run(*_where(args, seed))
    except checkpoints.OtherSettings as exc:
        return str(exc)
    return None


def _where(args: TrainArgs, seed: int) -> tuple[Path, dict[str, Any]]:
    return run_dir_for(args, seed), run_config(args, seed)


def pending(runs: list[GridRun]) -> list[GridRun]:
    """The runs not finished: the resumable skip."""
    return [(a, s) for a, s in runs if not finished(a, s)]


def seeds_first(runs: list[GridRun]) -> list[GridRun]:
    """The runs with the first seed of every env and method first, then the second seed's:
    a sweep stopped early has covered the grid once before it has repeated any of it."""
    rank: dict[int, int] = {}
    for _, seed in runs:
        rank.setdefault(seed, len(rank))
    return sorted(runs, key=lambda run: rank[run[1]])  # stable: grid order within a seed


def run_order(runs: list[GridRun]) -> list[GridRun]:
    """What is left to run, in ``seeds_first`` order ranked over the whole grid: ranking
    only what is left would run a later seed first when the first seed of the grid's first
    method is done."""
    return pending(seeds_first(runs))


def server_args_for(todo: list[GridRun]) -> TrainArgs:
    """The settings a shared hint server is started or named with: the first LLM run's."""
    needs_server = [a for a, _ in todo if a.hints == "llm"]
    return needs_server[0] if needs_server else TrainArgs()


def _run(args: TrainArgs, seed: int, server: HintServer | None) -> str:
    return str(Run(args, seed, server).train().run_dir)


def sweep(
    path: Path, *, ray: bool = False, ray_address: str | None = None, **overrides: Any
) -> list[Path]:
    """Runs what is missing of the grid; returns every run's folder, in grid order.

    ``ray``: each run is a Ray task (on the cluster at ``ray_address``, or a local Ray).
    """
    runs, processes = load_runs(path, **overrides)
    todo = run_order(runs)
    # A run resumed over results of other settings would replace them: refused, untouched.
    refused = {run_dir_for(a, s): why for a, s in todo if a.resume and (why := conflict(a, s))}
    todo = [(a, s) for a, s in todo if run_dir_for(a, s) not in refused]
    done = len(runs) - len(todo) - len(refused)
    print(f"{len(runs)} runs, {done} done already, {len(todo)} to go", end="")
    print(
        f", {len(refused)} refused (their folders hold other settings' results)" if refused else ""
    )
    for why in refused.values():
        print(f"refused: {why}", flush=True)
    pending_dirs = {run_dir_for(a, s) for a, s in todo} | set(refused)
    for args, seed in runs:
        where = run_dir_for(args, seed)
        if not args.save_states or where in pending_dirs:
            continue
        if STATES_FILE in (note := finished_run(where, run_config(args, seed))[1]):
            print(f"{where}: done already{note}", flush=True)
    if ray:
        from rl_trainer.running.ray_sweep import run_on_ray

        failures = refused | run_on_ray(todo, address=ray_address)
    else:
        failures = refused | _run_locally(todo, processes)
    if failures:
        raise SweepFailed(failures)
    return [run_dir_for(a, s) for a, s in runs]


def _run_locally(todo: list[GridRun], processes: int) -> dict[Path, str]:
    server_args = server_args_for(todo)
    # Every run process and a local hint server share the cores: each takes its share. A
    # student's runs start a server each (``server_per_run``): none is shared.
    per_run = server_per_run(server_args)
    at_once = min(processes, max(len(todo), 1))
    share = threads.share(at_once + (at_once if per_run else starts_local_server(server_args)))
    if per_run:
        server_args = TrainArgs()
    todo = [
        (a if a.torch_threads is not None else replace(a, torch_threads=share), s) for a, s in todo
    ]
    failures: dict[Path, str] = {}
    # A local server is warmed up as train's is: its runs' deadline comes from its latency.
    with hint_server(server_args, torch_threads=share) as server:
        context = multiprocessing.get_context("spawn")  # torch and forked threads do not mix
        with concurrent.futures.ProcessPoolExecutor(processes, mp_context=context) as pool:
            futures = {
                pool.submit(_run, a, s, server if a.hints == "llm" else None): run_dir_for(a, s)
                for a, s in todo
            }
            completed = concurrent.futures.as_completed(futures)
            for done, future in enumerate(completed, start=1):
                try:
                    print(f"[{done}/{len(todo)}] {future.result()}", flush=True)
                except Exception as error:  # one run's failure must not cost the others
                    failures[futures[future]] = repr(error)
                    print(f"[{done}/{len(todo)}] FAILED {futures[future]}: {error!r}", flush=True)
                    traceback.print_exception(error)
    return failures
