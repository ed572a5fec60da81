"""``hint-tune collect``: (request, answer) pairs from a teacher, as JSON lines.

States come from the teacher's own episodes and, DAgger-style, from ε-greedy episodes
(a random action with probability ε) that the teacher labels all the same, so that the
states an RL agent wanders into are covered too. Teachers:

- ``oracle``: the domain's oracle inside each env (the BabyAI bot for Minigrid), told the
  action really taken, so it replans after a random step;
- ``server``: any hint server (a larger model behind the openai or vllm backend): its
  hint is the label, and the teacher's policy;
- ``log``: a server's hint log (``HINT_LOG_PATH``), its valid answers as they are;
- ``states``: the states a learning agent visited (``rl-trainer train --save-states``), each
  labelled with the oracle's action saved with it: a DAgger round's data, the learner's own
  states with the bot's answer there. ``--states`` with ``--teacher oracle`` mixes them with
  the bot's own paths.
"""

from __future__ import annotations

import itertools
import random
from collections import deque
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import httpx
import numpy as np
import orjson

from hint_tune.data import Example, deduplicated, write_examples
from rl_trainer.domains import domain_for_env
from rl_trainer.domains.base import TrainerDomain, wire_request

Teacher = Literal["oracle", "server", "log", "states"]


@dataclass
class CollectArgs:
    """Collect a tuning set from a teacher."""

    out: Path = Path("runs/tune/data.jsonl")
    teacher: Teacher = "oracle"
    envs: tuple[str, ...] = ("BabyAI-GoToObj-v0", "BabyAI-OpenDoor-v0", "BabyAI-PickupLoc-v0")
    seeds: tuple[int, ...] = tuple(range(10_000, 10_100))
    """Env seeds, one episode per seed and ε. Keep them apart from the seeds hint-eval
    reports on (its default is 0, 1, ...)."""
    epsilons: tuple[float, ...] = (0.0, 0.25)
    """The behaviour policies: the teacher itself (0) and ε-greedy ones."""
    max_steps: int = 40
    """Steps per episode at most."""
    history: int = 4
    """Recent actions in each request (the trainer's --history)."""
    server: str = "http://127.0.0.1:8000"
    """teacher=server: the teacher's base URL."""
    server_options: dict[str, str] = field(default_factory=dict)
    """teacher=server: the prompt options it is asked with (unset: its defaults)."""
    api_key: str | None = None
    """teacher=server: its bearer key, if it needs one (never written to the set)."""
    logs: tuple[Path, ...] = ()
    """teacher=log: hint log files (rotated ones too: hints.jsonl.1, ...)."""
    states: tuple[Path, ...] = ()
    """teacher=states, or oracle (then mixed with its paths): ``rl-trainer train
    --save-states`` files (states.jsonl, or the run folders holding them); each state is
    labelled with the oracle's action saved with it (states where it had none are left
    out). Their seed is the run's and their step its frame, so a held-out split keeps whole
    runs apart (with one run's states alone, none is held out)."""
    rng_seed: int = 0
    """Seeds the ε draws."""
    dedupe: bool = True
    """Keep each distinct request once."""


def _batched(obs: dict[str, Any]) -> dict[str, np.ndarray]:
    return {k: np.asarray(v)[None] for k, v in obs.items()}


def _random_action(domain: TrainerDomain, info: dict[str, Any], rng: random.Random) -> int:
    mask = domain.action_mask(info)
    legal = [i for i in range(len(domain.actions)) if mask is None or mask[i]]
    return rng.choice(legal)


def rollouts(args: CollectArgs, label: Any, *, oracle: bool, teacher: str) -> Iterator[Example]:
    """Every state of every (env, seed, ε) episode with the teacher's label.

    ``label(request, info)`` is the teacher's action index for a state (None: it has none,
    and the episode ends there); the behaviour takes it, or a random action with prob. ε.
    """
    rng = random.Random(args.rng_seed)
    for env_id in args.envs:
        domain = domain_for_env(env_id)
        env = domain.make_env(env_id, oracle=oracle)
        try:
            for epsilon in args.epsilons:
                behaviour = "teacher" if epsilon == 0 else f"eps={epsilon:g}"
                for seed in args.seeds:
                    obs, info = env.reset(seed=seed)
                    # The last n actions, as the trainer's wrapper keeps them (n = 0: none).
                    past: deque[str] = deque(maxlen=args.history)
                    for step in range(args.max_steps):
                        request = wire_request(
                            domain.name,
                            domain.state_of(_batched(obs), 0),
                            domain.goal_of(info),
                            history=past,  # wire_request copies it
                        )
                        action = label(request, info)
                        if action is None:
                            break
                        yield Example(
                            request, domain.actions[action], teacher, env_id, seed, step, behaviour
                        )
                        if rng.random() < epsilon:
                            action = _random_action(domain, info, rng)
                        past.append(domain.actions[action])
                        obs, _, terminated, truncated, info = env.step(action)
                        if terminated or truncated:
                            break
        finally:
            env.close()


def from_oracle(args: CollectArgs) -> Iterator[Example]:
    def label(request: dict[str, Any], info: dict[str, Any]) -> int | None:
        action = info.get("oracle_action")
        return None if action is None else int(action)

    return rollouts(args, label, oracle=True, teacher="oracle")


def from_server(args: CollectArgs, client: httpx.Client) -> Iterator[Example]:
    def label(request: dict[str, Any], info: dict[str, Any]) -> int | None:
        body = {**request, "options": args.server_options} if args.server_options else request
        response = client.post("/v1/hint", json={**body, "deadline_ms": 60_000})
        response.raise_for_status()
        hint = response.json()
        return int(hint["action"]) if hint["available"] else None

    return rollouts(args, label, oracle=False, teacher="server")


def from_logs(paths: Sequence[Path]) -> Iterator[Example]:
    """The valid answers of hint logs, oldest file first (``x.2``, ``x.1``, then ``x``)."""
    for path in sorted(paths, key=lambda p: -_rotation(p)):
        with path.open("rb") as f:
            for line in f:
                if not line.strip():
                    continue
                entry = orjson.loads(line)
                if entry.get("action") is None:
                    continue  # an invalid answer teaches nothing
                request = dict(entry["request"])
                options = request.pop("options", None)
                request.pop("deadline_ms", None)
                yield Example(
                    request,
                    entry["action"],
                    "log",
                    answer=entry["answer"],
                    options=options,
                )


def from_states(paths: Sequence[Path]) -> Iterator[Example]:
    """The learner's saved states, each with the oracle's action there as its label (behaviour
    ``agent``: the agent, not the teacher, chose the actions that led there)."""
    from rl_trainer.core.saved_states import read_states

    for state in read_states(paths):
        if state.oracle is None:
            continue  # the bot gave up there: no label
        request = dict(state.request)
        request.pop("options", None)  # the run's prompt options: tuning renders its own
        request.pop("deadline_ms", None)
        yield Example(request, state.oracle, "oracle", state.env, state.seed, state.frame, "agent")


def _rotation(path: Path) -> int:
    suffix = path.suffix.lstrip(".")
    return int(suffix) if suffix.isdigit() else 0


def collect(args: CollectArgs) -> tuple[Path, int]:
    if args.teacher == "states" and not args.states:
        raise SystemExit("teacher=states needs --states FILE ...")
    if args.states and args.teacher not in ("states", "oracle"):
        raise SystemExit(f"--states is for teacher=states or oracle, not {args.teacher}")
    missing = [str(p) for p in args.states if not p.exists()]
    if missing:
        raise SystemExit(f"--states: no such file or folder: {', '.join(missing)}")
    if args.teacher == "states":
        examples: Iterator[Example] = from_states(args.states)
    elif args.teacher == "oracle":
        examples = itertools.chain(from_oracle(args), from_states(args.states))
    elif args.teacher == "log":
        if not args.logs:
            raise SystemExit("teacher=log needs --logs FILE ...")
        examples = from_logs(args.logs)
    else:
        headers = {"authorization": f"Bearer {args.api_key}"} if args.api_key else {}
        with httpx.Client(base_url=args.server, headers=headers, timeout=90) as client:
            found = list(from_server(args, client))
        examples = iter(found)
    kept = deduplicated(examples) if args.dedupe else list(examples)
    return args.out, write_examples(args.out, kept)
