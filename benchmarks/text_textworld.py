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
import time
from typing import Any

import numpy as np
import torch
from sb3_contrib import MaskablePPO
from sb3_contrib.common.maskable.policies import MaskableMultiInputActorCriticPolicy
from sb3_contrib.common.maskable.utils import get_action_masks
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from rl_trainer.core.hint_sources import OracleHints
from rl_trainer.core.wrappers import HintObservation
from rl_trainer.domains import get_domain
from rl_trainer.domains.text import TextEnvOptions
from rl_trainer.domains.text.textworld import game_files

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


def run(train: str, test: str, hinted: bool, frames: int, seed: int, limit: int) -> dict[str, Any]:
    venv = venv_for(train, 4, hinted, limit)
    model = MaskablePPO(
        MaskableMultiInputActorCriticPolicy,
        venv,
        n_steps=128,
        batch_size=256,
        n_epochs=4,
        learning_rate=2.5e-4,
        ent_coef=0.01,
        policy_kwargs={"features_extractor_class": DOMAIN.features_extractor()},
        seed=seed,
        device="cpu",
        verbose=0,
    )
    start = time.perf_counter()
    model.learn(frames)
    venv.close()
    result = held_out(model, test, hinted, limit)
    return {
        "method": "oracle f=1" if hinted else "baseline",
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
    args = parser.parse_args()
    torch.set_num_threads(1)
    for hinted in (False, True):
        print(json.dumps(run(args.train, args.test, hinted, args.frames, args.seed, args.limit)))


if __name__ == "__main__":
    main()
