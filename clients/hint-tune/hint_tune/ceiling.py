"""``hint-tune ceiling``: what a supervised CNN reaches on the same inputs and labels.

The tuned model sees one view, the mission and the recent actions; the BabyAI bot plans
with a memory of the whole room, so some of its actions cannot be read off a single view
and 100% agreement may be out of reach. A small network trained on the same tuning set (the
RL agent's own Minigrid CNN for the view, a GRU over the mission's words, the last actions
one-hot) and scored on the same held-out bot states as ``hint-eval`` tells how far a
hinter could go on these inputs.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hint_tune.data import deduplicated, read_examples
from hintrl_schemas.domains.minigrid import ACTIONS
from rl_trainer.domains.minigrid import MISSION_TOKENS, features_extractor, word_id
from rl_trainer.running.threads import use_threads

if TYPE_CHECKING:
    import torch

HISTORY = 4


@dataclass
class CeilingArgs:
    """Train a supervised CNN on a tuning set and score it on hint-eval's bot states."""

    data: tuple[Path, ...] = (Path("runs/tune/data.jsonl"),)
    envs: tuple[str, ...] = ("BabyAI-GoToObj-v0", "BabyAI-OpenDoor-v0", "BabyAI-PickupLoc-v0")
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4, 5)
    """The held-out env seeds (hint-eval's --seeds)."""
    max_states: int = 8
    history: int = HISTORY
    epochs: int = 40
    lr: float = 1e-3
    batch_size: int = 64
    seed: int = 0
    threads: int = 2


def features(requests: Sequence[dict[str, Any]]) -> dict[str, np.ndarray]:
    """The network's inputs for wire requests: the view, direction, mission, history."""
    n = len(requests)
    image = np.zeros((n, 7, 7, 3), dtype=np.float32)
    direction = np.zeros((n, 4), dtype=np.float32)
    mission = np.zeros((n, MISSION_TOKENS), dtype=np.int64)
    history = np.zeros((n, HISTORY * len(ACTIONS)), dtype=np.float32)
    for i, request in enumerate(requests):
        image[i] = np.asarray(request["state"]["image"], dtype=np.float32)
        direction[i, int(request["state"]["direction"])] = 1
        words = str(request["goal"]).lower().replace(",", "").split()[:MISSION_TOKENS]
        mission[i, : len(words)] = [word_id(w) for w in words]
        for j, action in enumerate(list(request.get("history", []))[-HISTORY:]):
            history[i, j * len(ACTIONS) + ACTIONS.index(action)] = 1
    return {"image": image, "direction": direction, "mission": mission, "history": history}


def _network() -> torch.nn.Module:
    import torch
    from gymnasium import spaces

    space = spaces.Dict(
        {
            "image": spaces.Box(0, 255, (7, 7, 3), dtype=np.uint8),
            "direction": spaces.Box(0, 1, (4,), dtype=np.float32),
            "history": spaces.Box(0, 1, (HISTORY * len(ACTIONS),), dtype=np.float32),
            "mission": spaces.Box(0, 255, (MISSION_TOKENS,), dtype=np.int64),
        }
    )
    body = features_extractor()(space)
    return torch.nn.Sequential(
        body, torch.nn.Linear(body.features_dim, 128), torch.nn.ReLU(), torch.nn.Linear(128, 7)
    )


def _tensors(batch: dict[str, np.ndarray], rows: Any = slice(None)) -> dict[str, torch.Tensor]:
    import torch

    return {k: torch.as_tensor(v[rows]) for k, v in batch.items()}


def ceiling(args: CeilingArgs) -> dict[str, float]:
    """Agreement with the bot per env (and ``all``) on the held-out states."""
    import torch

    from rl_trainer.domains.minigrid.evaluate import bot_visits

    use_threads(args.threads)
    torch.manual_seed(args.seed)
    examples = deduplicated(read_examples(args.data))
    inputs = features([e.request for e in examples])
    labels = torch.tensor([ACTIONS.index(e.action) for e in examples])
    network = _network()
    optimizer = torch.optim.Adam(network.parameters(), lr=args.lr)
    generator = torch.Generator().manual_seed(args.seed)
    for _ in range(args.epochs):
        order = torch.randperm(len(examples), generator=generator)
        for rows in order.split(args.batch_size):  # type: ignore[no-untyped-call]
            loss = torch.nn.functional.cross_entropy(
                network(_tensors(inputs, rows.numpy())), labels[rows]
            )
            optimizer.zero_grad()
            loss.backward()  # type: ignore[no-untyped-call]
            optimizer.step()
    network.eval()
    hits: dict[str, list[bool]] = defaultdict(list)
    for env_id in args.envs:
        visits = bot_visits(env_id, args.seeds, args.max_states, args.history)
        with torch.no_grad():
            guess = network(_tensors(features([v.request for v in visits]))).argmax(1)
        for visit, g in zip(visits, guess.tolist(), strict=True):
            hits[env_id].append(ACTIONS[g] == visit.reference)
    hits["all"] = [h for env_id in args.envs for h in hits[env_id]]
    return {env: round(100 * sum(h) / len(h), 1) for env, h in hits.items()}
