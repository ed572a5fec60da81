"""The faster BabyAI bot chooses exactly the original bot's actions."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from rl_trainer.domains.minigrid import make_env
from rl_trainer.domains.minigrid.bot import ViewMemo, fast_bot_class


def _actions(env_id: str, fast: bool, steps: int, seed: int) -> list[int | str | bytes]:
    """The bot's action, its search counters and the agent's view at every step of a run
    that follows the bot half the time (and resets twice in a row now and then)."""
    from minigrid.utils.baby_ai_bot import BabyAIBot

    env = make_env(env_id)
    base: Any = env.unwrapped
    if fast:
        views = ViewMemo(base)
    bot_class = fast_bot_class() if fast else BabyAIBot
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    bot = bot_class(base)
    taken: int | None = None
    chosen: list[int | str | bytes] = []
    for _ in range(steps):
        try:
            action = int(bot.replan(taken))
        except Exception as error:  # the bot gives up on some states: both must
            chosen.append(type(error).__name__)
            action = int(rng.integers(7))
        else:
            chosen.append(action)
        chosen.append(f"{bot.bfs_counter} {bot.bfs_step_counter}")
        taken = action if rng.random() < 0.5 else int(rng.integers(7))
        obs, _, terminated, truncated, _ = env.step(taken)
        chosen.append(obs["image"].tobytes())
        if terminated or truncated:
            for _ in range(1 + int(rng.random() < 0.2)):
                obs, _ = env.reset()
                chosen.append(obs["image"].tobytes())
                if fast:
                    views.forget()
            bot, taken = bot_class(base), None
    return chosen


@pytest.mark.parametrize(
    "env_id",
    [
        "BabyAI-GoToObj-v0",
        "BabyAI-OpenDoor-v0",
        "BabyAI-PickupLoc-v0",
        # Several rooms, and a ball blocking the door: the searches that ignore blockers.
        "BabyAI-BlockedUnlockPickup-v0",
    ],
)
def test_the_fast_bot_chooses_the_original_bots_actions_and_the_views_agree(env_id: str) -> None:
    assert _actions(env_id, True, 1500, seed=3) == _actions(env_id, False, 1500, seed=3)


def test_the_view_memo_recomputes_once_the_agent_moves() -> None:
    env = gym.make("BabyAI-GoToObj-v0")
    env.reset(seed=0)
    base: Any = env.unwrapped
    memo = ViewMemo(base)
    first = base.gen_obs_grid()
    assert base.gen_obs_grid() is first  # same state: from memory
    env.step(0)  # turn left: another view
    turned = base.gen_obs_grid()
    assert turned is not first
    assert not np.array_equal(turned[0].encode(turned[1]), first[0].encode(first[1]))
    memo.forget()
    assert base.gen_obs_grid() is not turned
