"""A run's record: one CSV row per finished episode, and the summary computed from them.

The summary's success figures are over a rolling window of the last 100 episodes (``window``:
the thesis used 1,000): the final rolling success (over fewer when the run had fewer, but at
least ``MIN_EPISODES``), and the frames at which the full window's success first reached 25,
50, 75 and 90% (null when it never did). Thresholds wait for a full window: over the first
few episodes luck alone crosses them (the thesis's rule too). Success is the env's
``is_success``; for Minigrid that is the thesis's "return > 0", since BabyAI rewards only a
success, and with a positive reward.

A finished run's log may be kept compressed (``episodes.csv.gz``, :func:`compress_logs`), so that
long runs' records stay light in a clone; every reader here takes either.
"""

from __future__ import annotations

import csv
import gzip
import io
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from rl_trainer.domains.base import is_success

WINDOW = 100
MIN_EPISODES = 10
THRESHOLDS = (0.25, 0.5, 0.75, 0.9)


@dataclass(frozen=True)
class Episode:
    frames: int
    """Environment frames (all envs) when the episode ended."""
    episode_return: float
    length: int
    success: bool
    hint_available: float | None
    """Share of the episode's steps taken under a hint; None without hints."""
    hint_followed: float | None
    """Share of those steps where the action was the hint's."""


FIELDS = [f for f in Episode.__dataclass_fields__]


class EpisodeLog:
    def __init__(self, path: Path, *, keep: int | None = None) -> None:
        """A new log at ``path``; or, with ``keep``, the log of a resumed run: its first
        ``keep`` episodes (those its checkpoint counted) stay, the rest go, and new ones
        follow them."""
        self.path = path
        self.episodes: list[Episode] = []
        # Line-buffered: a run killed at any moment leaves every episode it finished.
        if keep is None:
            self._file: TextIO = path.open("w", newline="", buffering=1)
            self._writer = csv.DictWriter(self._file, fieldnames=FIELDS)
            self._writer.writeheader()
        else:
            self.episodes = truncate(path, keep)
            self._file = path.open("a", newline="", buffering=1)
            self._writer = csv.DictWriter(self._file, fieldnames=FIELDS)

    def on_step(self, frames: int, infos: Iterable[dict[str, Any]]) -> None:
        """Records the episodes that ``infos`` end (VecMonitor's ``episode``); success is
        the env's ``is_success``, every domain's promise."""
        for info in infos:
            episode = info.get("episode")
            if episode is None:
                continue
            hints = info.get("hint_episode") or {}
            row = Episode(
                frames=frames,
                episode_return=round(float(episode["r"]), 4),
                length=int(episode["l"]),
                success=is_success(info),
                hint_available=hints.get("available"),
                hint_followed=hints.get("followed"),
            )
            self.episodes.append(row)
            self._writer.writerow(asdict(row))

    def flush(self) -> None:
        """Every row so far on disk (a checkpoint counts them: a kill must not lose any)."""
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()


def truncate(path: Path, keep: int) -> list[Episode]:
    """Keeps the header and the first ``keep`` rows of an episode log (atomically), and
    returns them; raises ``ValueError`` when it has fewer."""
    from rl_trainer.running.atomic import save_atomically

    lines = path.read_bytes().splitlines(keepends=True)
    kept = lines[: 1 + keep]
    if len(kept) < 1 + keep or not kept[-1].endswith(b"\n"):
        raise ValueError(f"{path} has fewer than {keep} whole episodes")
    save_atomically(path, lambda tmp: tmp.write_bytes(b"".join(kept)))
    return read_episodes(path)


def packed_log(path: Path) -> Path:
    """Where ``path`` (an ``episodes.csv``) is kept compressed."""
    return path.with_name(path.name + ".gz")


def stored_log(path: Path) -> Path:
    """``path`` (an ``episodes.csv``), or its compressed ``.gz`` beside it where only that is
    kept."""
    packed = packed_log(path)
    return packed if not path.exists() and packed.exists() else path


def log_bytes(path: Path) -> bytes:
    """The log's own bytes, whether it is kept plain or compressed."""
    path = stored_log(path)
    return gzip.decompress(path.read_bytes()) if path.suffix == ".gz" else path.read_bytes()


def read_episodes(path: Path) -> list[Episode]:
    """The episodes of an ``episodes.csv``, read from ``episodes.csv.gz`` where it was
    compressed."""

    def opt(value: str) -> float | None:
        return float(value) if value not in ("", "None") else None

    with io.StringIO(log_bytes(path).decode(), newline="") as f:
        return [
            Episode(
                frames=int(r["frames"]),
                episode_return=float(r["episode_return"]),
                length=int(r["length"]),
                success=r["success"] == "True",
                hint_available=opt(r["hint_available"]),
                hint_followed=opt(r["hint_followed"]),
            )
            for r in csv.DictReader(f)
        ]


def rolling_success(
    episodes: Sequence[Episode], window: int = WINDOW
) -> tuple[np.ndarray, np.ndarray]:
    """(frames, rolling success over the last ``window`` episodes) at each episode from the
    ``MIN_EPISODES``-th on."""
    return _rolling(episodes, [float(e.success) for e in episodes], window)


def rolling_return(
    episodes: Sequence[Episode], window: int = WINDOW
) -> tuple[np.ndarray, np.ndarray]:
    """As ``rolling_success``, of the episodes' returns (DoND's: a deal's worth, 0 to 10)."""
    return _rolling(episodes, [e.episode_return for e in episodes], window)


def _rolling(
    episodes: Sequence[Episode], values: Sequence[float], window: int
) -> tuple[np.ndarray, np.ndarray]:
    series = np.array(values, dtype=np.float64)
    frames = np.array([e.frames for e in episodes], dtype=np.int64)
    if len(series) < MIN_EPISODES:
        return frames[:0], series[:0]
    cumulative = np.concatenate([[0.0], np.cumsum(series)])
    ends = np.arange(1, len(series) + 1)
    starts = np.maximum(0, ends - window)
    rolling = (cumulative[ends] - cumulative[starts]) / (ends - starts)
    return frames[MIN_EPISODES - 1 :], rolling[MIN_EPISODES - 1 :]


def frames_to_success(
    summaries: Sequence[Mapping[str, Any]], key: str
) -> tuple[list[int | None], int]:
    """The seeds' frames to ``key``% success in training (None: never), leaving out the
    seeds that reached it by their first full window (a floor, not a figure), and how many
    those were."""
    floors = [key in s.get("reached_by_first_window", ()) for s in summaries]
    values = [s["frames_to_success"][key] for s, floor in zip(summaries, floors, strict=True)]
    return [v for v, floor in zip(values, floors, strict=True) if not floor], sum(floors)


def with_first_window(text: str, early: int) -> str:
    """A frames-to-threshold cell with the seeds that reached it by their first full window
    counted apart (a floor set by the window is no figure); those alone, the count alone.

    >>> with_first_window("24K", 0), with_first_window("52K", 1), with_first_window("", 3)
    ('24K', '52K (1 by the first window)', '3 by the first window')
    """
    if not early:
        return text
    note = f"{early} by the first window"
    return f"{text} ({note})" if text else note


def summarize(episodes: Sequence[Episode], window: int = WINDOW) -> dict[str, Any]:
    frames, rolling = rolling_success(episodes, window)
    full = slice(window - MIN_EPISODES, None)  # from the window-th episode on
    to_threshold: dict[str, int | None] = {}
    first_window: list[str] = []
    for t in THRESHOLDS:
        key = f"{round(t * 100)}"
        reached = np.nonzero(rolling[full] >= t)[0]
        if len(reached) and reached[0] == 0:
            # Reached by the first full window: its frame is when the run finished that
            # many episodes, a floor set by the window, not a figure to compare.
            first_window.append(key)
            to_threshold[key] = None
        else:
            to_threshold[key] = int(frames[full][reached[0]]) if len(reached) else None
    available = [e.hint_available for e in episodes if e.hint_available is not None]
    followed = [e.hint_followed for e in episodes if e.hint_followed is not None]
    return {
        "episodes": len(episodes),
        "window": window,
        "final_success": round(float(rolling[-1]), 4) if len(rolling) else None,
        "frames_to_success": to_threshold,
        "reached_by_first_window": first_window,
        "mean_return": round(float(np.mean([e.episode_return for e in episodes])), 4)
        if episodes
        else None,
        "hint_available": round(float(np.mean(available)), 4) if available else None,
        "hint_followed": round(float(np.mean(followed)), 4) if followed else None,
    }


def compress_logs(runs_dir: Path, over_bytes: int) -> list[Path]:
    """Compresses each finished run's ``episodes.csv`` (one beside a ``summary.json``) larger
    than ``over_bytes`` into ``episodes.csv.gz``, and removes the plain one once the packed one
    reads back to the same bytes. The gzip header carries no time or name, so compressing the
    same log twice gives the same file. Returns the logs compressed."""
    done = []
    for log in sorted(runs_dir.rglob("episodes.csv")):
        if not (log.parent / "summary.json").exists() or log.stat().st_size <= over_bytes:
            continue
        plain = log.read_bytes()
        packed = packed_log(log)
        packed.write_bytes(gzip.compress(plain, compresslevel=9, mtime=0))
        if gzip.decompress(packed.read_bytes()) != plain:
            packed.unlink()
            raise OSError(f"{packed}: did not read back as {log}; the plain log is kept")
        log.unlink()
        done.append(packed)
    return done
