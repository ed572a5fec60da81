"""``hint-tune collect | train | ceiling``: a teacher's answers in, a LoRA adapter out,
and the supervised CNN it is measured against.

``hint-server --adapter FOLDER`` then serves the adapter, and ``hint-eval`` measures it.
"""

from __future__ import annotations

import json
import logging
from typing import Annotated

import tyro

from hint_tune.ceiling import CeilingArgs
from hint_tune.collect import CollectArgs, collect
from hint_tune.train import TuneArgs


def main() -> None:
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    command = tyro.cli(
        Annotated[CollectArgs, tyro.conf.subcommand("collect")]
        | Annotated[TuneArgs, tyro.conf.subcommand("train")]
        | Annotated[CeilingArgs, tyro.conf.subcommand("ceiling")]
    )
    if isinstance(command, CollectArgs):
        path, n = collect(command)
        print(f"{n} examples in {path}")
    elif isinstance(command, CeilingArgs):
        from hint_tune.ceiling import ceiling

        for env, agree in ceiling(command).items():
            print(f"{env}: {agree}% agreement with the bot")
    else:
        from hint_tune.train import train

        manifest = train(command)
        shown = {k: v for k, v in manifest.items() if k != "history"}
        print(json.dumps(shown, indent=2))
        print(f"adapter: {command.out} (serve it: hint-server --adapter {command.out})")


if __name__ == "__main__":
    main()
