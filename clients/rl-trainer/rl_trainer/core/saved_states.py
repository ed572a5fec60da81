"""A sample of the states a run visits (``rl-trainer train --save-states N``), kept to score
hint sources on the learner's own states (``hint-eval --states``): its record and its
reservoirs; the VecEnv wrapper that offers the states is ``rl_trainer.core.state_sample``.

Each saved state is the wire request the hint server would receive for it (domain, state,
goal, the last p actions and the run's prompt options; no deadline), the oracle's action
there and the frame it was seen at. The sample is spread over the run: a reservoir per
third of the budget (early, middle, late), each of a third of N, so that every state of a
third has the same chance of being kept whatever the agent does later, and a late third
is never crowded out by an early one.

The oracle (the BabyAI bot) plans from what it saw earlier in the episode, so it cannot be
asked about a state alone: the run computes it in a share of the episodes
(``--hint-quality-sample``, drawn at each reset; every episode for oracle hints), and only
the states of those episodes are offered. The draws come from the envs' own generator for
the oracle and the sampler's, never from the global ones: training is the same with or
without a sample (``checkpoints.RESUME_NEUTRAL``).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

STATES_FILE = "states.jsonl"
"""The sample's file in the run's folder: one ``SavedState`` per line, by frame."""
STAGES = ("early", "middle", "late")
"""The thirds of a run's frames."""


def stage_of(frame: int, frames: int) -> str:
    """The third of a ``frames`` budget that ``frame`` falls in (a frame past the budget, as
    an algorithm's last rollout may reach, is late).

    >>> [stage_of(f, 900) for f in (0, 299, 300, 600, 950)]
    ['early', 'early', 'middle', 'late', 'late']
    """
    return STAGES[min(len(STAGES) - 1, 3 * frame // max(frames, 1))]


@dataclass(frozen=True)
class SavedState:
    """One visited state, as ``states.jsonl`` holds it."""

    env: str
    """The env id (a level)."""
    seed: int
    """The run's seed."""
    frame: int
    """The run's frames (all envs) when the state was seen."""
    frames: int
    """The run's budget, which ``stage`` is a third of."""
    oracle: str | None
    """The oracle's action there, by name; None where it had none (the bot gave up)."""
    request: dict[str, Any]
    """The wire request (``HintRequest`` as JSON) the hint server would receive."""

    @property
    def stage(self) -> str:
        return stage_of(self.frame, self.frames)

    def to_json(self) -> dict[str, Any]:
        return {**asdict(self), "stage": self.stage}

    @classmethod
    def from_json(cls, row: Mapping[str, Any]) -> SavedState:
        return cls(
            env=str(row["env"]),
            seed=int(row["seed"]),
            frame=int(row["frame"]),
            frames=int(row["frames"]),
            oracle=None if row["oracle"] is None else str(row["oracle"]),
            request=dict(row["request"]),
        )


def stage_sizes(n: int) -> tuple[int, ...]:
    """N states split over the thirds, the remainder to the earliest.

    >>> stage_sizes(200), stage_sizes(2)
    ((67, 67, 66), (1, 1, 0))
    """
    return tuple(n // len(STAGES) + (1 if s < n % len(STAGES) else 0) for s in range(len(STAGES)))


class StateReservoirs:
    """Reservoir sampling (Vitter's algorithm R) per third of a run of ``frames``: each
    third keeps a uniform sample of the states offered in it, of its share of ``n``.

    ``offer`` takes a function that makes the state, called only when the state is kept:
    building a wire request (Minigrid's image as lists) is the costly part.
    """

    def __init__(self, n: int, frames: int, seed: int) -> None:
        if n < 0:
            raise ValueError(f"--save-states must be at least 0, got {n}")
        self.frames = frames
        self.sizes = stage_sizes(n)
        self._kept: list[list[SavedState]] = [[] for _ in STAGES]
        self._seen = [0] * len(STAGES)
        self._rng = np.random.default_rng([seed, 0x57A7E])

    def offer(self, frame: int, make: Callable[[], SavedState]) -> None:
        s = STAGES.index(stage_of(frame, self.frames))
        size, kept = self.sizes[s], self._kept[s]
        self._seen[s] += 1
        if len(kept) < size:
            kept.append(make())
            return
        j = int(self._rng.integers(self._seen[s]))
        if j < size:
            kept[j] = make()

    def states(self) -> list[SavedState]:
        """The sample, by frame."""
        return sorted((s for kept in self._kept for s in kept), key=lambda s: s.frame)

    @property
    def seen(self) -> tuple[int, ...]:
        """States offered per third."""
        return tuple(self._seen)

    def state_dict(self) -> dict[str, Any]:
        return {
            "kept": [[s.to_json() for s in kept] for kept in self._kept],
            "seen": list(self._seen),
            "rng": self._rng.bit_generator.state,
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        # --save-states may change at resume (it leaves training as it is): each third keeps
        # at most its size now, so the file never holds more than asked.
        self._kept = [
            [SavedState.from_json(row) for row in kept][:size]
            for kept, size in zip(state["kept"], self.sizes, strict=True)
        ]
        self._seen = [int(n) for n in state["seen"]]
        self._rng.bit_generator.state = dict(state["rng"])


def read_states(paths: Iterable[Path]) -> list[SavedState]:
    """The states saved in ``paths`` (``states.jsonl`` files, or run folders holding one),
    in order."""
    out = []
    for path in paths:
        file = path / STATES_FILE if path.is_dir() else path
        for line in file.read_text().splitlines():
            if line.strip():
                out.append(SavedState.from_json(json.loads(line)))
    return out


def states_jsonl(states: Iterable[SavedState]) -> str:
    """``states`` as ``states.jsonl`` holds them, one compact JSON object a line."""
    return "".join(json.dumps(s.to_json(), separators=(",", ":")) + "\n" for s in states)
