"""``text-games``: a seeded set of small TextWorld games, made here by ``tw-make custom``
(game files are regenerated, never committed).

    text-games --out games/train --count 20 --seed 1000
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import tyro


@dataclass(frozen=True)
class GamesArgs:
    """What ``text-games`` makes."""

    out: Path
    """The folder the games go to (``game-<seed>.z8`` each, with tw-make's ``.json``)."""
    count: int = 1
    """How many games: seeds ``seed`` to ``seed + count - 1``."""
    seed: int = 1234
    """The first game's seed."""
    world_size: int = 3
    """Rooms per game."""
    nb_objects: int = 4
    """Objects per game."""
    quest_length: int = 3
    """Commands in the walkthrough."""


def tw_make() -> str:
    found = shutil.which("tw-make") or str(Path(sys.executable).with_name("tw-make"))
    if not Path(found).exists():
        raise SystemExit("text-games: tw-make not found; pip install -e '.[textworld]'")
    return found


def make_games(args: GamesArgs) -> list[Path]:
    args.out.mkdir(parents=True, exist_ok=True)
    made = []
    for seed in range(args.seed, args.seed + args.count):
        game = args.out / f"game-{seed}.z8"
        if not game.exists():
            subprocess.run(
                [
                    tw_make(),
                    "custom",
                    *("--world-size", str(args.world_size)),
                    *("--nb-objects", str(args.nb_objects)),
                    *("--quest-length", str(args.quest_length)),
                    *("--seed", str(seed)),
                    *("--output", str(game)),
                    "--silent",
                ],
                check=True,
            )
        made.append(game)
    return made


def main() -> None:
    for game in make_games(tyro.cli(GamesArgs)):
        print(game)
