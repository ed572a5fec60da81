"""MaskablePPO on a small TextWorld game set, without hints, with oracle hints at every
step (f=1), and with the embedded model's hints (f=5), scored by wins on held-out games of
the same difficulty (issue 29's Measure).

    text-games --out games/train --count 5 --seed 1000
    text-games --out games/heldout --count 20 --seed 2000
    python benchmarks/text_textworld.py games/train games/heldout --frames 20000
    python benchmarks/text_textworld.py games/train games/heldout --frames 4096 \
        --methods llm:prior none prior

Each held-out game is played once, greedily, with the agent's own kind of observation: the
hinted agent sees its source's hint there too (the walkthrough's next command for the
oracle, what "oracle-hinted agents win" means; the model's for ``llm:...``), the baseline
sees none. ``llm:USE`` trains with hints from a local hint server on the embedded model
(the trainer's own, as ``rl-trainer train --hints llm`` starts it, deadline from its warm-up)
every ``--llm-every`` steps, taken as ``--hint-use USE``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from sb3_contrib.common.maskable.utils import get_action_masks
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from rl_trainer.algos.models import build_model
from rl_trainer.core.hint_sources import HintProvider
from rl_trainer.core.wrappers import HintObservation
from rl_trainer.domains import get_domain
from rl_trainer.domains.text import TextEnvOptions
from rl_trainer.domains.text.textworld import game_files
from rl_trainer.running.parts import provider_for, schedule_for
from rl_trainer.running.server import hint_server
from rl_trainer.train import TrainArgs, train_args

DOMAIN = get_domain("text")


def venv_for(
    games: str, n: int, limit: int, hints: HintProvider | None = None, args: TrainArgs | None = None
) -> VecEnv:
    """``n`` envs over ``games``; with ``hints``, wrapped as the trainer wraps them (its
    cadence and schedule from ``args``, every step without)."""
    env_id = f"textworld:{games}"
    options = TextEnvOptions(text_step_limit=limit)
    venv: VecEnv = DummyVecEnv([lambda: DOMAIN.make_env(env_id, oracle=True, options=options)] * n)
    if hints is None:
        return venv
    if args is None:
        return HintObservation(venv, hints, domain=DOMAIN)
    return HintObservation(
        venv,
        hints,
        hint_every=args.hint_every,
        domain=DOMAIN,
        schedule=schedule_for(args, args.seeds[0]),
    )


def held_out(
    model: Any, games: str, limit: int, hints: HintProvider | None, args: TrainArgs | None
) -> dict[str, Any]:
    venv = venv_for(games, 1, limit, hints, args)
    wins, steps = [], []
    for k in range(len(game_files(games))):
        venv.seed(k)  # TextWorldEnv: seed k plays game k
        obs = venv.reset()
        for t in range(1, limit + 1):
            action, _ = model.predict(obs, action_masks=get_action_masks(venv), deterministic=True)
            obs, _, dones, infos = venv.step(action)
            if dones[0]:
                wins.append(bool(infos[0]["is_success"]))
                steps.append(t)
                break
    venv.close()
    won = [s for s, w in zip(steps, wins, strict=True) if w]
    return {
        "games": len(wins),
        "win_rate": float(np.mean(wins)),
        "mean_steps_to_win": float(np.mean(won)) if won else None,
    }


def run(
    train: str, test: str, method: str, frames: int, seed: int, limit: int, llm_every: int
) -> dict[str, Any]:
    """``method``: ``none`` (the baseline), a ``--hint-use`` for oracle hints at every step,
    or ``llm:`` and one for the embedded model's hints every ``llm_every`` steps."""
    source, _, hint_use = method.rpartition(":")
    llm = source == "llm"
    args = train_args(
        domain="text",
        env=f"textworld:{train}",
        algo="ppo",
        hints="none" if method == "none" else "llm" if llm else "oracle",
        hint_every=llm_every if llm else 1,
        hint_use="observation" if method == "none" else hint_use,
        n_envs=4,
        seeds=(seed,),
        frames=frames,
        text_step_limit=limit,
        out=Path(tempfile.mkdtemp()),
    )
    # The run builder's hint server: a local one is warmed up and sets the deadline.
    with hint_server(args, torch_threads=1) as server:
        args = args if server is None else server.settle(args)
        hints = provider_for(args, seed, None if server is None else server.urls)
        venv = venv_for(train, args.n_envs, limit, hints, args if llm else None)
        # The trainer's own MaskablePPO (its settings, and --hint-use's policy or loss).
        model = build_model(args, venv, seed, args.out / "tb")
        start = time.perf_counter()
        model.learn(frames)
        train_s = time.perf_counter() - start
        venv.close()
        wrapper = venv if isinstance(venv, HintObservation) else None
        shown = None if wrapper is None else wrapper.quality.summary(DOMAIN.actions)
        neutral = None if wrapper is None else dict(wrapper.unavailable)  # by reason
        result = held_out(model, test, limit, hints, args if llm else None)
    source_label = f"llm f={llm_every}" if llm else "oracle f=1"
    label = "baseline" if method == "none" else f"{source_label}, {hint_use}"
    return {
        "method": label,
        "frames": frames,
        "seed": seed,
        "train_s": round(train_s, 1),
        "training_hints_matched_oracle": shown,
        "training_hints_neutral": neutral,
        **result,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("train", help="folder of training games")
    parser.add_argument("test", help="folder of held-out games")
    parser.add_argument("--frames", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--limit", type=int, default=30, help="steps per episode")
    parser.add_argument(
        "--methods",
        nargs="+",
        default=["none", "observation", "prior"],
        help="none (the baseline), --hint-use values for oracle hints at f=1, and llm:USE",
    )
    parser.add_argument("--llm-every", type=int, default=5, help="the model's hint cadence")
    args = parser.parse_args()
    torch.set_num_threads(1)
    for method in args.methods:
        result = run(
            args.train, args.test, method, args.frames, args.seed, args.limit, args.llm_every
        )
        print(json.dumps(result), flush=True)


if __name__ == "__main__":
    main()
