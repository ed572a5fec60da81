"""BabyAI's bot, at half its cost and with the same actions.

Profiled on GoToObj, the bot's ``replan`` is more than half of an oracle run's env time, and
most of that is not planning: its ``_process_obs`` asks the env for the agent's view
(``gen_obs_grid``, a slice of the grid turned and ray-cast for visibility) that the env has
just computed for its own observation, then marks the visible cells in a Python loop over
the 7×7 view. Here the env keeps its last view for as long as the agent's state is the one
it was computed for (``ViewMemo``), and the bot marks the cells with one numpy assignment.
Nothing else of the bot changes: ``tests/trainer/test_minigrid_bot.py`` checks that it
chooses exactly the original's actions, step for step.
"""

from __future__ import annotations

from functools import cache
from typing import Any

import numpy as np


class ViewMemo:
    """Replaces an env's ``gen_obs_grid`` with one that answers the same call from memory
    while the agent's state is unchanged: the same step of the same episode, position,
    direction and carried object. Nothing in Minigrid changes the grid between the env's
    observation at the end of a step and the next ``step`` or ``reset``. ``forget`` is
    called at every reset, since a new episode starts again at step 0."""

    def __init__(self, env: Any) -> None:
        self._compute = env.gen_obs_grid
        self._env = env
        self._key: tuple[Any, ...] | None = None
        self._view: Any = None
        env.gen_obs_grid = self

    def __call__(self, agent_view_size: int | None = None) -> Any:
        if agent_view_size is not None:  # another size (a render): not what is kept
            return self._compute(agent_view_size)
        env = self._env
        key = (env.step_count, *env.agent_pos, env.agent_dir, id(env.carrying), id(env.grid))
        if key != self._key:
            self._view, self._key = self._compute(), key
        return self._view

    def forget(self) -> None:
        self._key = None


@cache
def fast_bot_class() -> type[Any]:
    """The bot's class, made on first use so that importing this module stays light."""
    from minigrid.utils.baby_ai_bot import BabyAIBot

    class FastBabyAIBot(BabyAIBot):
        def _process_obs(self) -> None:
            env = self.mission.unwrapped
            _, visible = env.gen_obs_grid()
            size = env.agent_view_size
            forward, right = np.asarray(env.dir_vec), np.asarray(env.right_vec)
            top_left = np.asarray(env.agent_pos) + forward * (size - 1) - right * (size // 2)
            view_i, view_j = np.nonzero(visible)
            cells = top_left - np.outer(view_j, forward) + np.outer(view_i, right)
            width, height = self.vis_mask.shape
            inside = (
                (cells[:, 0] >= 0)
                & (cells[:, 0] < width)
                & (cells[:, 1] >= 0)
                & (cells[:, 1] < height)
            )
            self.vis_mask[cells[inside, 0], cells[inside, 1]] = True

    return FastBabyAIBot
