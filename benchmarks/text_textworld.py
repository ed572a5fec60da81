"""MaskablePPO on a small TextWorld game set, without hints and with oracle hints at every
step (f=1), scored by wins on held-out games of the same difficulty (issue 29's Measure).

    text-games --out games/train --count 5 --seed 1000
    text-games --out games/heldout --count 20 --seed 2000
    python benchmarks/text_textworld.py games/train games/heldout --frames 20000

Each held-out game is played once, greedily, with the agent's own kind of observation: the
hinted agent sees the walkthrough's next command as its hint there too (what "oracle-hinted
agents win" means), the baseline sees none.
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

from rl_trainer.core.hint_sources import OracleHints
from rl_trainer.core.wrappers import HintObservation
from rl_trainer.domains import get_domain
from rl_trainer.domains.text import TextEnvOptions
from rl_trainer.domains.text.textworld import game_files
from rl_trainer.train import TrainArgs, build_model

DOMAIN = get_domain("text")


def venv_for(games: str, n: int, hinted: bool, limit: int) -> VecEnv:
    env_id = f"textworld:{games}"
    options = TextEnvOptions(text_step_limit=limit)
    venv: VecEnv = DummyVecEnv([lambda: DOMAIN.make_env(env_id, oracle=True, options=options)] * n)
    return HintObservation(venv, OracleHints(DOMAIN.actions), domain=DOMAIN) if hinted else venv


def held_out(model: Any, games: str, hinted: bool, limit: int) -> dict[str, Any]:
    venv = venv_for(games, 1, hinted, limit)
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
    train: str, test: str, hint_use: str | None, frames: int, seed: int, limit: int
) -> dict[str, Any]:
    """``hint_use`` None: the baseline; else oracle hints at every step, used that way."""
    hinted = hint_use is not None
    venv = venv_for(train, 4, hinted, limit)
    args = TrainArgs(
        domain="text",
        env=f"textworld:{train}",
        algo="ppo",
        hints="oracle" if hinted else "none",
        hint_use=hint_use or "observation",  # type: ignore[arg-type]
        frames=frames,
        out=Path(tempfile.mkdtemp()),
    )
    # The trainer's own MaskablePPO (its settings, and --hint-use's policy or loss).
    model = build_model(args, venv, seed, args.out / "tb")
    start = time.perf_counter()
    model.learn(frames)
    venv.close()
    result = held_out(model, test, hinted, limit)
    return {
        "method": f"oracle f=1, {hint_use}" if hinted else "baseline",
        "frames": frames,
        "seed": seed,
        "train_s": round(time.perf_counter() - start, 1),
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
        help="none (the baseline) and --hint-use values for oracle hints at f=1",
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    for method in args.methods:
        use = None if method == "none" else method
        print(json.dumps(run(args.train, args.test, use, args.frames, args.seed, args.limit)))


if __name__ == "__main__":
    main()
