"""BabyAI's bot, at half its cost and with the same actions.

Profiled on GoToObj, the bot's ``replan`` is more than half of an oracle run's env time, and
most of that is not planning: its ``_process_obs`` asks the env for the agent's view
(``gen_obs_grid``, a slice of the grid turned and ray-cast for visibility) that the env has
just computed for its own observation, then marks the visible cells in a Python loop over
the 7×7 view. Here the env keeps its last view for as long as the agent's state is the one
it was computed for (``ViewMemo``), and the bot marks the cells with one numpy assignment.
Its breadth-first search runs twice per step: the original pops its queue with
``queue = queue[1:]`` (a copy of the whole queue per visited cell), reads each cell through
``Grid.get`` and the visibility through numpy scalar indexing. Here the same search, in the
same order, pops a deque and reads plain lists: about a quarter less bot time per step, but
0 to 8% of a training run's frames/s (BENCHMARKS.md, Trainer). Nothing else of the bot
changes: ``tests/trainer/test_minigrid_bot.py`` checks that it chooses exactly the
original's actions, step for step.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np


class ViewMemo:
    """Replaces an env's ``gen_obs_grid`` with one that answers the same call from memory
    while the agent's state is the one it was computed in: the same step count, position
    and direction, the same grid object and the same carried object (compared by identity,
    and held, so that a new grid can never pass for the old one). Minigrid's ``step``
    changes the grid before the observation it ends with, and a reset makes a new grid;
    ``forget`` is called at every reset all the same, since some levels (PutNext) change
    the grid after their reset's observation."""

    def __init__(self, env: Any) -> None:
        self._compute = env.gen_obs_grid
        self._env = env
        self._key: tuple[Any, ...] | None = None
        self._grid: Any = None
        self._carrying: Any = None
        self._view: Any = None
        env.gen_obs_grid = self

    def __call__(self, agent_view_size: int | None = None) -> Any:
        if agent_view_size is not None:  # another size (a render): not what is kept
            return self._compute(agent_view_size)
        env = self._env
        key = (env.step_count, *env.agent_pos, env.agent_dir)
        if key != self._key or env.grid is not self._grid or env.carrying is not self._carrying:
            self._view = self._compute()
            self._key, self._grid, self._carrying = key, env.grid, env.carrying
        return self._view

    def forget(self) -> None:
        self._key = self._grid = self._carrying = self._view = None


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

        def _breadth_first_search(
            self,
            initial_states: list[tuple[int, int, int, int]],
            accept_fn: Callable[[tuple[int, int], Any], bool],
            ignore_blockers: bool,
        ) -> tuple[Any, Any, dict[tuple[int, int], Any]]:
            self.bfs_counter += 1
            grid = self.mission.unwrapped.grid
            width, height, cells = grid.width, grid.height, grid.grid
            seen = self.vis_mask.tolist()
            queue: deque[tuple[tuple[int, int, int, int], tuple[int, int] | None]] = deque(
                (state, None) for state in initial_states
            )
            previous_pos: dict[tuple[int, int], Any] = {}
            steps = 0
            try:
                while queue:
                    (i, j, di, dj), prev_pos = queue.popleft()
                    if (i, j) in previous_pos:
                        continue
                    steps += 1
                    if not (0 <= i < width and 0 <= j < height):
                        raise AssertionError  # what Grid.get raises there
                    cell = cells[j * width + i]
                    previous_pos[(i, j)] = prev_pos
                    if accept_fn((i, j), cell):
                        path = []
                        pos = (i, j)
                        while pos:
                            path.append(pos)
                            pos = previous_pos[pos]
                        return path, (i, j), previous_pos
                    if not seen[i][j]:
                        continue
                    if cell:
                        if cell.type == "wall":
                            continue
                        if cell.type == "door":
                            if not cell.is_open:
                                continue
                        elif not ignore_blockers:
                            continue
                    # Straight on first: the original's preference for not turning. A cell
                    # already visited would be skipped when popped, so it is not queued.
                    for k, step in ((di, dj), (dj, di), (-dj, -di), (-di, -dj)):
                        if (i + k, j + step) not in previous_pos:
                            queue.append(((i + k, j + step, k, step), (i, j)))
                return None, None, previous_pos
            finally:
                self.bfs_step_counter += steps

    return FastBabyAIBot
