"""Minigrid and BabyAI through the generic text domain: a worked example of a describer, an
action list and an oracle for an env that is not a text env (``described``).

The describer says the agent's 7×7 view in the style of BabyAI-Text (GLAM, lamorel): one
sentence for the nearest wall straight ahead, to the left and to the right, and one for each
object in view, counted in steps from the agent; the goal is the mission. The commands are
BabyAI-Text's names of Minigrid's seven actions, in Minigrid's order. The oracle is the
BabyAI bot, as the Minigrid domain makes it: ``bot_env`` puts its action into
``info["oracle_action"]``, which the action list turns into its command.

```bash
rl-trainer train --domain text --env rl_trainer.domains.text.babyai:go_to_obj \\
  --text-describer rl_trainer.domains.text.babyai:describe \\
  --text-actions rl_trainer.domains.text.babyai:COMMANDS --hints oracle
```

Another level is a function of yours, ``return bot_env("BabyAI-PickupLoc-v0")``; an env
without the bot is ``--env minigrid:BabyAI-GoToObj-v0`` (no ``--hints oracle`` then).

>>> view = empty_view()
>>> for x in range(7):
...     view[x][3] = (2, 5, 0)  # a wall across, 3 steps ahead
>>> view[2][4] = (6, 0, 0)  # a red ball 1 step left and 2 steps forward
>>> view[4][6] = (4, 2, 1)  # a closed blue door just to the right, hiding what is past it
>>> view[0][6] = (2, 5, 0)  # a wall 3 steps to the left
>>> print(describe({"image": view, "mission": "go to the red ball"}, {})[0])
You see a wall 3 steps forward
You see a wall 3 steps left
You see a closed blue door 1 step right
You see a red ball 1 step left and 2 steps forward
>>> COMMANDS[2], len(COMMANDS)
('go forward', 7)
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from hintrl_schemas.domains.minigrid import AGENT, COLORS, DOOR_STATES, OBJECTS

COMMANDS: list[str] = ["turn left", "turn right", "go forward", "pick up", "drop", "toggle", "done"]
"""Minigrid's actions (left, right, forward, pickup, drop, toggle, done) as BabyAI-Text names
them: command i plays action i."""

_WALL, _SEEN_THROUGH = OBJECTS.index("wall"), {OBJECTS.index("empty"), OBJECTS.index("floor")}
_OBJECTS = frozenset(OBJECTS.index(k) for k in ("door", "key", "ball", "box", "goal", "lava"))


def _steps(n: int, way: str) -> str:
    return f"{n} step{'' if n == 1 else 's'} {way}"


def _named(kind: str, color: int, state: int) -> str:
    if kind == "lava":
        return "lava"
    name = f"{COLORS[color]} {kind}"
    if kind == "door":
        name = f"{DOOR_STATES[state]} {name}"
    return f"{'an' if name[0] in 'aeiou' else 'a'} {name}"


def _nearest_wall(image: np.ndarray, start: tuple[int, int], step: tuple[int, int]) -> int | None:
    """Steps from ``start`` to the first wall along ``step``, seen through empty floor only:
    an object in the way hides it, as in BabyAI-Text, and so does a cell out of sight."""
    x, y = start
    size = image.shape[0]
    for n in range(1, size):
        x, y = x + step[0], y + step[1]
        if not (0 <= x < size and 0 <= y < size):
            return None
        kind = int(image[x, y, 0])
        if kind == _WALL:
            return n
        if kind not in _SEEN_THROUGH:
            return None
    return None


def view_sentences(image: Any) -> list[str]:
    """The view (Minigrid's ``image``, indexed [x][y], the agent at the bottom centre facing
    up, towards ``y = 0``) in BabyAI-Text's sentences: what the agent carries, the nearest
    walls forward, left and right, then each object, nearest first."""
    view = np.asarray(image, dtype=np.int64)
    size = view.shape[0]
    if view.ndim != 3 or view.shape != (size, size, 3) or (view[:, :, 0] == AGENT).any():
        raise ValueError(
            "the BabyAI describer reads the agent's own view (a square image without the "
            f"agent in it), not an image of shape {view.shape} or a full grid"
        )
    ax, ay = size // 2, size - 1
    sentences = []
    held = view[ax, ay]
    if int(held[0]) in _OBJECTS:
        sentences.append(f"You carry {_named(OBJECTS[held[0]], int(held[1]), int(held[2]))}")
    for way, step in (("forward", (0, -1)), ("left", (-1, 0)), ("right", (1, 0))):
        wall = _nearest_wall(view, (ax, ay), step)
        if wall is not None:
            sentences.append(f"You see a wall {_steps(wall, way)}")
    seen = []
    for x in range(size):
        for y in range(size):
            kind = int(view[x, y, 0])
            if kind in _OBJECTS and (x, y) != (ax, ay):
                ahead, side = ay - y, x - ax
                name = _named(OBJECTS[kind], int(view[x, y, 1]), int(view[x, y, 2]))
                seen.append((ahead + abs(side), ahead, side, name))
    for _, ahead, side, name in sorted(seen):
        places = [_steps(abs(side), "left" if side < 0 else "right")] if side else []
        places += [_steps(ahead, "forward")] if ahead else []
        sentences.append(f"You see {name} {' and '.join(places)}")
    return sentences or ["You see nothing but floor"]


def describe(obs: Mapping[str, Any], info: Mapping[str, Any]) -> tuple[str, str]:
    """The describer (``--text-describer``): the view in words, a sentence a line, and the
    mission as the goal, from the info (the Minigrid domain's envs) or the observation
    (Minigrid's own)."""
    mission = info.get("mission", obs.get("mission", ""))
    return "\n".join(view_sentences(obs["image"])), str(mission)


def empty_view(size: int = 7) -> list[list[tuple[int, int, int]]]:
    """A view of empty floor, ``[x][y]`` (for examples and tests)."""
    empty = (OBJECTS.index("empty"), 0, 0)
    return [[empty] * size for _ in range(size)]


def bot_env(env_id: str) -> gym.Env[Any, Any]:
    """``env_id`` as the Minigrid domain makes it (its observation the view and direction,
    the mission in the info), with the BabyAI bot's next action in every info. The bot
    replans from the action really played, and runs at every step whether hints use it or
    not."""
    from rl_trainer.domains import get_domain

    return get_domain("minigrid").make_env(env_id, oracle=True)


def go_to_obj() -> gym.Env[Any, Any]:
    """``--env rl_trainer.domains.text.babyai:go_to_obj``: BabyAI-GoToObj-v0 with the bot."""
    return bot_env("BabyAI-GoToObj-v0")


__all__ = ["COMMANDS", "bot_env", "describe", "go_to_obj", "view_sentences"]
