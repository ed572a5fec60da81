"""The student hinter's input for a Minigrid state: the view, the mission and the history.

Each cell of the 7×7 view (a full grid is turned so that the agent faces up and cut to the
7×7 cells ahead, as Minigrid cuts its own view) is one-hot in object, colour and door state,
with two more flags: whether its object is the mission's kind and whether its colour is the
mission's colour. Those two let a small network find the mission's object where one-hot
inputs alone would need a product of two of them. Then the mission's verb, kind and colour,
the direction, and the last ``HISTORY`` actions, one-hot each.

>>> from hintrl_schemas.domains.minigrid import EXAMPLE_REQUEST, MinigridHintRequest
>>> features(MinigridHintRequest.model_validate(EXAMPLE_REQUEST)).shape
(1131,)
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from hintrl_schemas.domains.minigrid import (
    ACTIONS,
    COLORS,
    DOOR_STATES,
    OBJECTS,
    MinigridHintRequest,
    agent_cell,
    egocentric,
    is_full_grid,
    parse_mission,
)

if TYPE_CHECKING:
    import numpy as np

VIEW = 7
HISTORY = 4
VERBS = ("goto", "open", "pickup", "put")
_CELL = len(OBJECTS) + len(COLORS) + len(DOOR_STATES) + 2
SIZE = VIEW * VIEW * _CELL + len(VERBS) + len(OBJECTS) + len(COLORS) + 4 + HISTORY * len(ACTIONS)


def _view(request: MinigridHintRequest) -> list[list[tuple[int, int, int]]]:
    """The 7×7 cells ahead of the agent, facing up, ``[x][y]``; unseen past a grid's edge
    (a view of another size is cut or padded the same way)."""
    state = egocentric(request.state)
    image = [[tuple(cell) for cell in column] for column in state.image]
    if not is_full_grid(state) and len(image) == VIEW:
        return image  # type: ignore[return-value]
    ax, ay = agent_cell(state)
    unseen = (OBJECTS.index("unseen"), 0, 0)
    view = []
    for x in range(ax - VIEW // 2, ax + VIEW // 2 + 1):
        column = []
        for y in range(ay - VIEW + 1, ay + 1):
            inside = 0 <= x < len(image) and 0 <= y < len(image[0])
            column.append(image[x][y] if inside else unseen)
        view.append(column)
    # The agent's own cell, as a view shows it (a grid's holds the agent's glyph).
    view[VIEW // 2][VIEW - 1] = (OBJECTS.index("empty"), 0, 0)
    return view  # type: ignore[return-value]


def features(request: MinigridHintRequest) -> np.ndarray:
    import numpy as np

    view = np.asarray(_view(request), dtype=np.int64).reshape(VIEW * VIEW, 3)
    target = parse_mission(request.goal)
    kind = OBJECTS.index(target.kind) if target and target.kind in OBJECTS else -1
    color = COLORS.index(target.color) if target and target.color in COLORS else -1
    cells = np.zeros((VIEW * VIEW, _CELL), dtype=np.float32)
    rows = np.arange(VIEW * VIEW)
    cells[rows, view[:, 0]] = 1
    cells[rows, len(OBJECTS) + view[:, 1]] = 1
    cells[rows, len(OBJECTS) + len(COLORS) + np.minimum(view[:, 2], 2)] = 1
    cells[:, -2] = view[:, 0] == kind
    # A colour means something only on an object (walls and floors are grey too).
    cells[:, -1] = (view[:, 1] == color) & (view[:, 0] > OBJECTS.index("wall"))
    mission = np.zeros(len(VERBS) + len(OBJECTS) + len(COLORS), dtype=np.float32)
    if target is not None:
        mission[VERBS.index(target.verb)] = 1
    if kind >= 0:
        mission[len(VERBS) + kind] = 1
    if color >= 0:
        mission[len(VERBS) + len(OBJECTS) + color] = 1
    direction = np.zeros(4, dtype=np.float32)
    direction[request.state.direction] = 1
    history = np.zeros((HISTORY, len(ACTIONS)), dtype=np.float32)
    recent = request.history[-HISTORY:]
    for slot, action in enumerate(recent, start=HISTORY - len(recent)):
        history[slot, ACTIONS.index(action.value)] = 1
    return np.concatenate([cells.ravel(), mission, direction, history.ravel()])
