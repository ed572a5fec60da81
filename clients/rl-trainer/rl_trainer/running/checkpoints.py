"""A training run's checkpoints (``--checkpoint-every``) and its resumption (``--resume``).

A checkpoint is one file in the run's ``checkpoints/`` folder, ``frame-<frames>.ckpt``: a
``torch.save`` of a ``Checkpoint`` as a dict. It is written atomically (a temp file in the
same folder, flushed to disk, then ``os.replace``), so a run killed at any moment leaves
whole checkpoints only, and the last ``KEEP`` are kept: should the newest not load, the one
before it does. It holds

- the model and its optimiser: an SB3 model's own zip (``model.save``, taken at a rollout
  boundary, after the update, so that no rollout buffer need be kept), and an off-policy
  model's replay buffer (``save_replay_buffer``); our masked DQN's and REINFORCE's
  ``state_dict`` (networks, optimiser, replay buffer, ε and step counters);
- the frames and the episodes counted (``episodes.csv`` keeps its first ``episodes`` rows
  on resume: the episodes played after the checkpoint are played again, never twice);
- the run's other counted state, each part's ``state_dict`` (``Stateful``): the hint
  wrapper's counters and its schedule, the hint source's RNG, the hint client's counts (the
  ledger's inputs), the evaluation's curves;
- the RNG states of Python's ``random``, NumPy's global generator and torch;
- the run's settings (``config``), so that a checkpoint of other settings (another budget,
  say) is never resumed, and the frames of the earlier resumptions.

It cannot hold the envs' own state (a Minigrid maze half walked, its RNG), the episodes
under way at the checkpoint, the hint client's near cache, its breakers and in-flight late
calls, or a self-play opponent older than the model. A resumed run therefore starts fresh
episodes, its envs reseeded deterministically at ``resume_env_seed`` (the seed plus an
offset from the frames), so that resuming from the same checkpoint twice plays the same
episodes; the frames of the episodes cut off count, their episodes do not.
"""

from __future__ import annotations

import io
import os
import random
import re
import shutil
import tempfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from rl_trainer.running.atomic import save_atomically

if TYPE_CHECKING:
    from rl_trainer.running.runlog import EpisodeLog

FOLDER = "checkpoints"
"""The checkpoints' folder in a run's folder."""
KEEP = 2
"""Checkpoints kept: the newest, and one to fall back on."""
FORMAT = 1
"""Bumped when a checkpoint's contents change; another format is not resumed."""
DEFAULT_FROM_FRAMES = 100_000
"""Budgets below this get no checkpoints by default: rerunning them costs minutes."""
DEFAULT_SHARE = 20
"""By default a run is checkpointed every 1/20 (5%) of its frames ..."""
DEFAULT_MAX_EVERY = 50_000
"""... or every 50,000 frames when that is sooner (about a minute of a CPU run)."""
RESUME_SEED_OFFSET = 1_000_000
"""A resumed run's envs are seeded at seed + this + the checkpoint's frames: apart from the
training envs' first seeds and the evaluation's (rl_trainer.algos.evaluation.EVAL_SEED_BASE
and up, for any budget below a billion frames)."""
RESUME_NEUTRAL = frozenset(
    {
        "progress",
        "plot",
        "json",
        "resume",
        "checkpoint_every",
        "torch_threads",
        "vec",
        "out",
        "server",
        "api_key",
        "client_id",
        "deadline_ms",
        "python",
        "metrics_window",
        "price_per_mtok",
        "eval_every",
        "eval_episodes",
        "eval_greedy",
        "save_states",
    }
)
"""Settings that change how a run is run or reported, not what it learns: the one notion of
"the same run" that ``--resume`` and a sweep's skip share (``recorded``, ``resumable``). The
folder (``out``) and the server's address may move; ``deadline_ms`` is measured afresh by
each local server's warm-up; ``metrics_window`` only reads the episodes; the evaluation
at matched frames plays levels of its own with an RNG of its own, so training is the same
with or without it (a run from before it existed is the same run, without its figures); so
does the sample of states (``save_states``), whose oracle and draws are the envs' and its
own."""
NAME = re.compile(r"frame-(\d+)\.ckpt")
"""A checkpoint's name; its number orders them (another tool's may differ: ``hint-tune``)."""


def default_every(frames: int) -> int | None:
    """The checkpoint interval for a budget of ``frames`` when ``--checkpoint-every`` is
    unset: none below ``DEFAULT_FROM_FRAMES``, else 5% of the frames, at most 50,000."""
    if frames < DEFAULT_FROM_FRAMES:
        return None
    return min(DEFAULT_MAX_EVERY, frames // DEFAULT_SHARE)


def every_for(checkpoint_every: int | None, frames: int) -> int | None:
    """``--checkpoint-every`` as frames between checkpoints (None: none)."""
    if checkpoint_every is None:
        return default_every(frames)
    if checkpoint_every < 0:
        raise ValueError(f"--checkpoint-every must be at least 0, got {checkpoint_every}")
    return checkpoint_every or None


def resume_env_seed(seed: int, frames: int) -> int:
    """The envs' seed of a run resumed at ``frames``: deterministic, and not one its envs
    were seeded with before."""
    return seed + RESUME_SEED_OFFSET + frames


@runtime_checkable
class Stateful(Protocol):
    """A part of a run whose counters a checkpoint keeps."""

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: Mapping[str, Any]) -> None: ...


@dataclass
class Checkpoint:
    frames: int
    """The model's frames (all envs) at the checkpoint."""
    episodes: int
    """Episodes recorded in ``episodes.csv`` by then."""
    model: Any
    """An SB3 model's zip (bytes), or our algorithm's ``state_dict``."""
    replay_buffer: bytes | None = None
    """An SB3 off-policy model's replay buffer (its pickle)."""
    parts: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Each ``Stateful`` part's ``state_dict``, by name."""
    rng: dict[str, Any] = field(default_factory=dict)
    config: dict[str, Any] = field(default_factory=dict)
    """The run's settings (``config.json``'s, without the API key)."""
    resumed_from: list[int] = field(default_factory=list)
    """The frames of the checkpoints this run was resumed from before."""
    format: int = FORMAT


# Files ---------------------------------------------------------------------------------------


def path_for(folder: Path, frames: int) -> Path:
    return folder / f"frame-{frames:012d}.ckpt"


def all_checkpoints(folder: Path, name: re.Pattern[str] = NAME) -> list[Path]:
    """The checkpoints in ``folder``, oldest first (temp files left by a kill are not)."""
    if not folder.is_dir():
        return []
    found = [(int(m.group(1)), p) for p in folder.iterdir() if (m := name.fullmatch(p.name))]
    return [p for _, p in sorted(found)]


def latest(folder: Path, name: re.Pattern[str] = NAME) -> Path | None:
    """The newest checkpoint in ``folder``, if any."""
    found = all_checkpoints(folder, name)
    return found[-1] if found else None


def prune(folder: Path, keep: int = KEEP, name: re.Pattern[str] = NAME) -> None:
    """Removes all but the newest ``keep`` checkpoints (files or folders), and the temp
    files left by a kill."""
    found = all_checkpoints(folder, name)
    for old in found[:-keep] if keep > 0 else found:
        if old.is_dir():  # out of the way in one step, then removed: never half a checkpoint
            trash = Path(tempfile.mkdtemp(prefix=f".{old.name}.", suffix=".tmp", dir=folder))
            os.replace(old, trash / old.name)
            shutil.rmtree(trash, ignore_errors=True)
        else:
            old.unlink(missing_ok=True)
    for tmp in folder.glob(".*.tmp"):
        shutil.rmtree(tmp, ignore_errors=True)


def clear(folder: Path) -> None:
    """No checkpoints at all (a finished run's: it resumes as finished)."""
    shutil.rmtree(folder, ignore_errors=True)


STALE = "checkpoints.stale"
"""Where a run starting afresh puts an earlier run's checkpoints and episodes (one set)."""


def set_aside(run_dir: Path) -> Path | None:
    """Moves an earlier run's checkpoints, with the ``episodes.csv`` they count, to
    ``STALE`` (replacing an older set there), so that a run starting afresh neither resumes
    from them nor destroys them; None when there were none."""
    folder = run_dir / FOLDER
    if not all_checkpoints(folder):
        clear(folder)
        return None
    stale = run_dir / STALE
    clear(stale)
    os.replace(folder, stale)
    episodes = run_dir / "episodes.csv"
    if episodes.exists():
        shutil.copy2(episodes, stale / episodes.name)
    return stale


class OtherSettings(ValueError):
    """The run's folder holds results (a summary, checkpoints) of other settings, or of
    settings it did not record: resuming would replace them, so nothing is touched."""


SUMMARY = "summary.json"


def recorded(
    run_dir: Path, config: Mapping[str, Any], defaults: Mapping[str, Any] | None = None
) -> tuple[dict[str, Any] | None, str | None]:
    """The run's ``summary.json`` when it finished with ``config``'s settings (but
    ``RESUME_NEUTRAL``'s), with a note when that is taken on trust; (None, None) when none
    finished. ``OtherSettings`` when the summary is of other settings, or records none (an
    older run's) and another budget: an older summary of the same budget counts as this
    run's, since nothing else can be told of it.

    ``defaults``: each setting's default, which a summary written before the setting
    existed ran at."""
    import json

    path = run_dir / SUMMARY
    if not path.exists():
        return None, None
    try:
        summary: dict[str, Any] = json.loads(path.read_text())
    except json.JSONDecodeError:  # written by a run that was stopped mid-write
        return None, None
    now = saved_config(config)
    if "config" not in summary:
        frames = summary.get("frames")
        if frames == now.get("frames"):
            return (
                summary,
                f"{path} records no settings (an older run's): finished at {frames:,} frames",
            )
        raise OtherSettings(
            f"{path} records no settings (an older run's) and is of {frames} frames, not "
            f"{now.get('frames')}: move it away to train this run there, or leave --resume off"
        )
    changed = differences(summary["config"], now, defaults)
    if changed:
        raise OtherSettings(
            f"{path} is of other settings ({described(summary['config'], now, changed, defaults)}):"
            " move the run away to train this one there, leave --resume off to train over it,"
            " or name this method apart (--name)"
        )
    return summary, None


def save(folder: Path, checkpoint: Checkpoint, keep: int = KEEP) -> Path:
    """Writes ``checkpoint`` atomically into ``folder`` and prunes the older ones."""
    import torch

    def write(path: Path) -> None:
        with path.open("wb") as f:
            # Not asdict: it rebuilds a Counter from its items and so mangles it.
            torch.save({f.name: getattr(checkpoint, f.name) for f in fields(checkpoint)}, f)

    path = save_atomically(path_for(folder, checkpoint.frames), write)
    prune(folder, keep)
    return path


def load(path: Path) -> Checkpoint:
    """A checkpoint this module wrote (it unpickles: load only a run's own files)."""
    import torch

    saved = torch.load(path, map_location="cpu", weights_only=False)
    if not isinstance(saved, dict) or saved.get("format") != FORMAT:
        raise ValueError(f"{path}: not a checkpoint of format {FORMAT}")
    return Checkpoint(**saved)


def newest_loadable(folder: Path) -> tuple[Checkpoint, Path] | None:
    """The newest checkpoint that loads, falling back to older ones."""
    for path in reversed(all_checkpoints(folder)):
        try:
            return load(path), path
        except Exception:  # a damaged file (a full disk, say): the one before it
            continue
    return None


# RNG -------------------------------------------------------------------------------------------


def rng_state() -> dict[str, Any]:
    """Python's, NumPy's global and torch's RNG states, CUDA's too where there is one (a
    tuning run on a GPU draws its dropout there)."""
    import torch

    return {
        "python": random.getstate(),
        "numpy": np.random.get_state(),
        "torch": torch.get_rng_state(),
        "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None,
    }


def set_rng_state(state: Mapping[str, Any]) -> None:
    import torch

    random.setstate(state["python"])
    np.random.set_state(state["numpy"])
    torch.set_rng_state(state["torch"])
    if state.get("cuda") is not None and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


# Models ----------------------------------------------------------------------------------------


def model_state(model: Any) -> tuple[Any, bytes | None]:
    """(the model's state, an SB3 off-policy model's replay buffer)."""
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

    if not isinstance(model, BaseAlgorithm):
        return model.state_dict(), None
    zipped = io.BytesIO()
    model.save(zipped)
    if not isinstance(model, OffPolicyAlgorithm):
        return zipped.getvalue(), None
    replay = io.BytesIO()
    model.save_replay_buffer(replay)
    return zipped.getvalue(), replay.getvalue()


def restored_model(model: Any, checkpoint: Checkpoint, venv: Any) -> Any:
    """``model`` (built afresh for the run) with the checkpoint's state: our algorithms load
    it in place; an SB3 model is loaded anew on ``venv`` (its class and policy class taken
    from ``model``, so that factory-made ones need not unpickle)."""
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

    if not isinstance(model, BaseAlgorithm):
        model.load_state_dict(checkpoint.model)
        return model
    loaded = type(model).load(
        io.BytesIO(checkpoint.model),
        env=venv,
        device=model.device,
        custom_objects={"policy_class": model.policy_class},
    )
    if isinstance(loaded, OffPolicyAlgorithm) and checkpoint.replay_buffer is not None:
        loaded.load_replay_buffer(io.BytesIO(checkpoint.replay_buffer))
    return loaded


# Runs ------------------------------------------------------------------------------------------


def saved_config(config: Mapping[str, Any]) -> dict[str, Any]:
    """The settings a checkpoint records: JSON's values, without the API key."""
    import json

    plain: dict[str, Any] = json.loads(json.dumps(dict(config), default=str))
    plain.pop("api_key", None)
    return plain


def _decays_the_prior(config: Mapping[str, Any], defaults: Mapping[str, Any] | None) -> bool:
    hints = _value(config, "hints", defaults)
    hint_use = str(_value(config, "hint_use", defaults) or "")
    return hints != "none" and "prior" in hint_use and bool(_value(config, "prior_decay", defaults))


QUALIFIES: dict[str, Callable[[Mapping[str, Any], Mapping[str, Any] | None], bool]] = {
    "prior_decay_unit": _decays_the_prior
}
"""A setting that changes nothing unless its condition holds (the prior decays: hints, a
prior hint use, a decay): two runs differ in it only where either meets the condition."""


def differences(
    saved: Mapping[str, Any], now: Mapping[str, Any], defaults: Mapping[str, Any] | None = None
) -> list[str]:
    """The settings that differ between a saved run and this one, but for
    ``RESUME_NEUTRAL``'s: this run's settings (one that no longer exists, in ``saved`` alone,
    cannot be honoured either way), a setting missing from ``saved`` read as its default in
    ``defaults``."""
    keys = set(now) - RESUME_NEUTRAL
    moot = {
        k
        for k, matters in QUALIFIES.items()
        if not matters(saved, defaults) and not matters(now, defaults)
    }
    return sorted(k for k in keys - moot if _value(saved, k, defaults) != _value(now, k, defaults))


def _value(config: Mapping[str, Any], key: str, defaults: Mapping[str, Any] | None) -> Any:
    """A setting's value; one a run recorded before the setting existed ran at its default
    (a run saved before ``--student`` ran without one)."""
    return config[key] if key in config else (defaults or {}).get(key)


def described(
    saved: Mapping[str, Any],
    now: Mapping[str, Any],
    keys: Sequence[str],
    defaults: Mapping[str, Any] | None = None,
) -> str:
    """``keys`` with both values: ``frames 1024, now 2048``."""
    return "; ".join(
        f"{k} {_value(saved, k, defaults)!r}, now {_value(now, k, defaults)!r}" for k in keys
    )


def resumable(
    run_dir: Path, config: Mapping[str, Any], defaults: Mapping[str, Any] | None = None
) -> tuple[Checkpoint | None, str]:
    """The run's newest checkpoint, to be resumed with ``config``, or None; and a line that
    says which, or why it starts afresh. ``OtherSettings`` when the checkpoint is of other
    settings (starting afresh would set it aside: a mistyped flag must not do that)."""
    found = newest_loadable(run_dir / FOLDER)
    if found is None:
        return None, f"no checkpoint in {run_dir / FOLDER}: starting afresh"
    checkpoint, path = found
    now = saved_config(config)
    changed = differences(checkpoint.config, now, defaults)
    if changed:
        raise OtherSettings(
            f"{path} is of other settings ({described(checkpoint.config, now, changed, defaults)}):"
            " leave --resume off to start afresh (its checkpoints are set aside), or name this"
            " method apart (--name)"
        )
    rows = _episode_rows(run_dir / "episodes.csv")
    if rows < checkpoint.episodes:
        return None, (
            f"episodes.csv has {rows} episodes, {path} counted {checkpoint.episodes}: "
            "starting afresh"
        )
    return checkpoint, f"resuming from {path} (frame {checkpoint.frames:,})"


def _episode_rows(path: Path) -> int:
    """Whole rows after the header (a kill mid-write may leave part of one)."""
    if not path.exists():
        return 0
    return max(0, path.read_bytes().count(b"\n") - 1)


class CheckpointClock:
    """Which boundaries (where the agent's state is whole: after an update) get a
    checkpoint: the last before ``every`` frames have passed since the previous one, so that
    a kill loses at most ``every`` frames (every boundary gets one if they are further
    apart). The frames between boundaries are taken from the last two seen."""

    def __init__(self, every: int, start: int = 0) -> None:
        if every < 1:
            raise ValueError(f"a checkpoint every {every} frames")
        self.every = every
        self.last = start
        """The frames of the last checkpoint (or the run's start)."""
        self._previous = start

    def due(self, frames: int) -> bool:
        step = frames - self._previous
        self._previous = frames
        return frames > self.last and frames + step > self.last + self.every

    def saved(self, frames: int) -> None:
        self.last = frames


class RunCheckpoints:
    """A run's checkpoints: ``at_boundary`` saves one when due, ``restore`` puts the run's
    counted state back from one (``restored_model`` the model, first)."""

    def __init__(
        self,
        run_dir: Path,
        every: int | None,
        episodes: EpisodeLog,
        parts: Mapping[str, Stateful],
        config: Mapping[str, Any],
        resumed_from: Sequence[int] = (),
    ) -> None:
        self.folder = run_dir / FOLDER
        self.episodes = episodes
        self.parts = dict(parts)
        self.config = saved_config(config)
        self.resumed_from = list(resumed_from)
        start = self.resumed_from[-1] if self.resumed_from else 0
        self.clock = None if every is None else CheckpointClock(every, start)

    def at_boundary(self, model: Any) -> None:
        if self.clock is not None and self.clock.due(int(model.num_timesteps)):
            self.save(model)

    def save(self, model: Any) -> Path:
        frames = int(model.num_timesteps)
        self.episodes.flush()  # every episode the checkpoint counts is on disk before it
        state, replay = model_state(model)
        checkpoint = Checkpoint(
            frames=frames,
            episodes=len(self.episodes.episodes),
            model=state,
            replay_buffer=replay,
            parts={name: part.state_dict() for name, part in self.parts.items()},
            rng=rng_state(),
            config=self.config,
            resumed_from=self.resumed_from,
        )
        path = save(self.folder, checkpoint)
        if self.clock is not None:
            self.clock.saved(frames)
        return path

    def restore(self, checkpoint: Checkpoint, venv: Any, seed: int) -> None:
        """The parts' counters, the envs reseeded for the resumed frames, and the RNGs (last:
        building and loading the model seeded them)."""
        for name, part in self.parts.items():
            if name in checkpoint.parts:
                part.load_state_dict(checkpoint.parts[name])
        venv.seed(resume_env_seed(seed, checkpoint.frames))
        set_rng_state(checkpoint.rng)
