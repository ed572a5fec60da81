"""The tuning set: one JSON line per (request, answer) pair.

A line holds the wire request *without* prompt options, the teacher's primitive action, and
where it came from (teacher, env, seed, step, behaviour). Prompts are rendered only at
training time, by the server's own templates, so one set trains any encoding, prompting or
abstraction, and what is trained is what the server will show the model.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import orjson


@dataclass(frozen=True)
class Example:
    request: dict[str, Any]
    """A wire ``HintRequest`` (domain, state, goal, history), options left out."""
    action: str
    """The teacher's primitive action, by name."""
    teacher: str
    """oracle, server or log."""
    env_id: str = ""
    seed: int = -1
    """The env seed of its episode (-1: unknown, e.g. from a hint log): splits are by seed,
    so held-out states come from episodes never trained on."""
    step: int = 0
    behaviour: str = "teacher"
    """Who chose the actions that led here: the teacher, or ε-greedy (``eps=0.3``)."""
    answer: str | None = None
    """The teacher's own answer when it gave one in an abstraction (server, log)."""
    options: dict[str, str] | None = None
    """The options that answer was given under."""


def write_examples(path: Path, examples: Iterable[Example]) -> int:
    path.parent.mkdir(parents=True, exist_ok=True)
    n = 0
    with path.open("wb") as f:
        for example in examples:
            f.write(orjson.dumps(asdict(example)) + b"\n")
            n += 1
    return n


def read_examples(paths: Sequence[Path]) -> Iterator[Example]:
    for path in paths:
        with path.open("rb") as f:
            for line in f:
                if line.strip():
                    yield Example(**orjson.loads(line))


def deduplicated(examples: Iterable[Example]) -> list[Example]:
    """The first example of each distinct request: a revisited state teaches nothing new
    and would cost a training step each time."""
    seen: set[bytes] = set()
    out = []
    for example in examples:
        key = orjson.dumps(example.request, option=orjson.OPT_SORT_KEYS)
        if key not in seen:
            seen.add(key)
            out.append(example)
    return out


def split_by_seed(
    examples: Sequence[Example], held_out: float
) -> tuple[list[Example], list[Example]]:
    """(train, held-out): every ``1/held_out``-th env seed (by rank) goes to held-out, so
    no held-out state shares an episode with a trained one."""
    if held_out <= 0:
        return list(examples), []
    seeds = sorted({(e.env_id, e.seed) for e in examples})
    every = max(2, round(1 / held_out))
    chosen = {s for i, s in enumerate(seeds) if i % every == every - 1}
    train = [e for e in examples if (e.env_id, e.seed) not in chosen]
    test = [e for e in examples if (e.env_id, e.seed) in chosen]
    return train, test
