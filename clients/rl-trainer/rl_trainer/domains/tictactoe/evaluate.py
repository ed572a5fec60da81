"""``hint-eval --domain tictactoe``: TicTacToe hint quality (the thesis's Tables 5.7 and 5.8).

States come from games against the random and the heuristic opponent with fixed seeds; the
agent's seat (drawn by the env) plays uniformly random legal moves, so that the states
cover won, lost and balanced positions rather than only the oracle's own line. In every
state the agent is to move, each prompt variant is asked, with the available moves listed
in the prompt and without (then all 9 cells are allowed answers, and an occupied one comes
back as the neutral hint with ``reason: invalid_output``).

Reported per variant:

- validity: invalid moves % (an occupied cell, or any other unavailable hint) and invalid
  games % (games with at least one invalid answer), Table 5.8;
- against minimax (the perfect negamax oracle) and against a trained masked DQN: exact
  match (the reference's move), optimal-set match (one of minimax's optimal moves; for the
  DQN, one within ``DQN_TIE`` of its best Q-value) and symmetric match (some symmetry of
  the square that maps the board to itself maps the hint to the reference's move), Table 5.7;
- the same figures for the trivial hints: uniform over the legal moves (exact expectation
  per state) and the win/block/centre/corner heuristic.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import httpx
import numpy as np

from rl_trainer.domains.tictactoe.env import (
    CELLS,
    Board,
    TicTacToeEnv,
    heuristic_move,
    legal_moves,
    mask_of,
    observe,
    oracle_move,
    solve,
    to_move,
)
from rl_trainer.evaluation.core import ask, median_latency, rate_columns, write_csv

OPPONENTS = ("random", "heuristic")
DQN_TIE = 0.01
"""Q-values within this of the best count as the DQN's optimal set (returns are ±1)."""


# Symmetries of the square ---------------------------------------------------------------------


def _cell_map(transform: Callable[[int, int], tuple[int, int]]) -> tuple[int, ...]:
    """Where each cell (row-major, as the actions number them) goes under ``transform``."""
    out = []
    for k in range(CELLS):
        r, c = transform(*divmod(k, 3))
        out.append(3 * r + c)
    return tuple(out)


def _compose(f: tuple[int, ...], g: tuple[int, ...]) -> tuple[int, ...]:
    """f after g."""
    return tuple(f[g[k]] for k in range(CELLS))


_ROTATE = _cell_map(lambda r, c: (c, 2 - r))  # a quarter turn clockwise
_MIRROR = _cell_map(lambda r, c: (r, 2 - c))  # left-right


def _dihedral() -> tuple[tuple[int, ...], ...]:
    identity = tuple(range(CELLS))
    rotations = [identity]
    for _ in range(3):
        rotations.append(_compose(_ROTATE, rotations[-1]))
    return tuple(rotations + [_compose(r, _MIRROR) for r in rotations])


SYMMETRIES = _dihedral()
"""The 8 symmetries of the square (4 rotations, 4 reflections) as cell permutations: the
dihedral group as a whole, not a few reflections applied one at a time."""


def transform(board: Board, g: tuple[int, ...]) -> Board:
    out = [0] * CELLS
    for k, mark in enumerate(board):
        out[g[k]] = mark
    return tuple(out)


def equivalent_moves(board: Board, move: int) -> set[int]:
    """The cells that a symmetry fixing ``board`` sends ``move`` to (``move`` included)."""
    return {g[move] for g in SYMMETRIES if transform(board, g) == board}


def matches_symmetrically(board: Board, hint: int, reference: int) -> bool:
    """Some symmetry maps the board to itself and ``hint`` to ``reference``.

    The symmetries fixing a board form a group, so the relation is symmetric in the moves.
    """
    return reference in equivalent_moves(board, hint)


# References -----------------------------------------------------------------------------------


class Reference(Protocol):
    name: str

    def move(self, board: Board) -> int: ...

    def optimal(self, board: Board) -> set[int]: ...


class Minimax:
    name = "minimax"

    def move(self, board: Board) -> int:
        return oracle_move(board)

    def optimal(self, board: Board) -> set[int]:
        return set(solve(board).moves)


class TrainedDQN:
    """A frozen masked DQN (``rl_trainer.algos.masked_dqn.GreedyPolicy``) playing the side to
    move."""

    name = "dqn"

    def __init__(self, policy: Any) -> None:
        self.policy = policy

    def _q(self, board: Board) -> np.ndarray:
        values: np.ndarray = self.policy.q_values({"board": observe(board, to_move(board))})
        return values

    def move(self, board: Board) -> int:
        return int(self.policy.act({"board": observe(board, to_move(board))}, mask_of(board)))

    def optimal(self, board: Board) -> set[int]:
        q = self._q(board)
        legal = legal_moves(board)
        best = max(q[m] for m in legal)
        return {m for m in legal if q[m] >= best - DQN_TIE}


def trained_dqn(path: Path | None, frames: int, seed: int, save_to: Path) -> TrainedDQN:
    """The DQN reference: loaded from ``path``, else trained against the random opponent
    (fixed seed) and saved to ``save_to`` so that a later run can load the same one."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    from rl_trainer.algos.masked_dqn import GreedyPolicy, MaskedDQN

    if path is not None:
        return TrainedDQN(GreedyPolicy.load(path))
    venv = DummyVecEnv([lambda: TicTacToeEnv("random")])
    venv.seed(seed)
    agent = MaskedDQN(venv, seed=seed).learn(frames)
    venv.close()
    save_to.parent.mkdir(parents=True, exist_ok=True)
    agent.save(save_to)
    return TrainedDQN(agent.frozen_policy())


# States ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Position:
    """A state where the agent is to move, in one game."""

    opponent: str
    seed: int
    ply: int
    board: Board
    obs: dict[str, np.ndarray] = field(compare=False, hash=False)
    info: dict[str, Any] = field(compare=False, hash=False)

    @property
    def game(self) -> str:
        return f"{self.opponent}:{self.seed}"


def game_positions(opponents: Sequence[str], seeds: Sequence[int]) -> list[Position]:
    positions = []
    for opponent in opponents:
        for seed in seeds:
            env = TicTacToeEnv(opponent, oracle=True)  # type: ignore[arg-type]
            rng = np.random.default_rng(seed)
            obs, info = env.reset(seed=seed)
            done, ply = False, 0
            while not done:
                board = env.board
                positions.append(Position(opponent, seed, ply, board, obs, info))
                obs, _, done, _, info = env.step(int(rng.choice(legal_moves(board))))
                ply += 1
            env.close()
    return positions


# Scoring --------------------------------------------------------------------------------------


@dataclass
class Scores:
    """One hinting policy (a variant or a baseline) on a set of positions."""

    name: str
    positions: int = 0
    invalid: int = 0
    invalid_games: set[str] = field(default_factory=set)
    games: set[str] = field(default_factory=set)
    hits: dict[str, float] = field(default_factory=dict)
    latency_ms: list[float] = field(default_factory=list)

    def add(self, key: str, value: float) -> None:
        self.hits[key] = self.hits.get(key, 0.0) + value


def score_hint(
    scores: Scores, position: Position, hint: int | None, references: Sequence[Reference]
) -> dict[str, Any]:
    """Adds one hint (None: unavailable or occupied) to ``scores``; the per-state row."""
    board = position.board
    scores.positions += 1
    scores.games.add(position.game)
    row: dict[str, Any] = {"hint": "" if hint is None else hint}
    valid = hint is not None and hint in legal_moves(board)
    if not valid:
        scores.invalid += 1
        scores.invalid_games.add(position.game)
    for ref in references:
        move = ref.move(board)
        exact = valid and hint == move
        optimal = valid and hint in ref.optimal(board)
        symmetric = valid and hint is not None and matches_symmetrically(board, hint, move)
        for metric, value in (("exact", exact), ("optimal", optimal), ("symmetric", symmetric)):
            scores.add(f"{ref.name}_{metric}", float(value))
            row[f"{ref.name}_{metric}"] = int(value)
    return row


def score_uniform(scores: Scores, position: Position, references: Sequence[Reference]) -> None:
    """The exact expectation of a uniform legal move, per state."""
    board = position.board
    legal = legal_moves(board)
    scores.positions += 1
    scores.games.add(position.game)
    for ref in references:
        move = ref.move(board)
        symmetric = equivalent_moves(board, move) & set(legal)
        for metric, good in (
            ("exact", {move}),
            ("optimal", ref.optimal(board)),
            ("symmetric", symmetric),
        ):
            scores.add(f"{ref.name}_{metric}", len(good & set(legal)) / len(legal))


METRICS = ("exact", "optimal", "symmetric")


def summary(scores: Scores, references: Sequence[Reference]) -> dict[str, Any]:
    n = scores.positions
    row: dict[str, Any] = {
        "variant": scores.name,
        "states": n,
        "games": len(scores.games),
        "invalid_moves_pct": round(100 * scores.invalid / n, 1),
        "invalid_games_pct": round(100 * len(scores.invalid_games) / len(scores.games), 1),
    }
    for ref in references:
        for metric in METRICS:
            key = f"{ref.name}_{metric}"
            row |= rate_columns(key, scores.hits.get(key, 0.0), n)
    row["latency_ms_p50"] = median_latency(scores.latency_ms)
    return row


def markdown(rows: Sequence[dict[str, Any]], references: Sequence[Reference]) -> str:
    head = ["variant", "states", "invalid moves %", "invalid games %"]
    head += [f"{r.name} {m} %" for r in references for m in METRICS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in rows:
        cells = [row["variant"], row["states"], row["invalid_moves_pct"]]
        cells.append(row["invalid_games_pct"])
        for r in references:
            for m in METRICS:
                key = f"{r.name}_{m}"
                cells.append(f"{row[key + '_pct']} ({row[key + '_ci']})")
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(lines)


# Asking the server ----------------------------------------------------------------------------

RequestOf = Callable[[Position, dict[str, Any]], dict[str, Any]]


def evaluate_tictactoe(
    client: httpx.Client,
    positions: Sequence[Position],
    variants: Sequence[dict[str, Any]],
    references: Sequence[Reference],
    request_of: RequestOf,
    *,
    batch_size: int,
    retries: int,
    out: Path,
) -> str:
    """Every variant (a dict of options) on ``positions``, beside the trivial hints."""
    rows, state_rows = [], []
    uniform = Scores("baseline: uniform legal move")
    heuristic = Scores("baseline: win/block/centre/corner")
    for p in positions:
        score_uniform(uniform, p, references)
        score_hint(heuristic, p, heuristic_move(p.board), references)
    rows += [summary(uniform, references), summary(heuristic, references)]
    for options in variants:
        name = "/".join(str(v) for v in options.values())
        scores = Scores(name)
        for start in range(0, len(positions), batch_size):
            chunk = positions[start : start + batch_size]
            requests = [request_of(p, options) for p in chunk]
            hints = ask(client, requests, retries=retries)
            for p, hint in zip(chunk, hints, strict=True):
                scores.latency_ms.append(hint["latency_ms"])
                action = hint["action"] if hint["available"] else None
                row = score_hint(scores, p, action, references)
                state_rows.append(
                    {"variant": name, "game": p.game, "ply": p.ply}
                    | {"board": "".join(map(str, p.board)), "reason": hint.get("reason") or ""}
                    | row
                )
        rows.append(summary(scores, references))
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "tictactoe_eval.csv", rows)
    if state_rows:
        write_csv(out / "tictactoe_eval_states.csv", state_rows)
    table = markdown(rows, references)
    (out / "tictactoe_eval.md").write_text(table + "\n")
    return table


def tictactoe_request(
    position: Position, options: dict[str, Any], deadline_ms: int
) -> dict[str, Any]:
    """The wire request the trainer would send in this position (its domain's own state)."""
    from rl_trainer.domains import get_domain
    from rl_trainer.domains.base import wire_request

    domain = get_domain("tictactoe")
    state = domain.state_of({"board": position.obs["board"][None]}, 0)
    return wire_request(
        domain.name,
        state,
        domain.goal_of(position.info),
        options=options,
        deadline_ms=deadline_ms,
    )


def run_tictactoe(client: httpx.Client, args: Any) -> str:
    """``hint-eval --domain tictactoe`` (``args`` is ``rl_trainer.evaluation.cli.EvalArgs``)."""
    positions = game_positions(args.opponents, args.env_seeds())
    dqn = trained_dqn(args.dqn_path, args.dqn_frames, args.dqn_seed, args.out / "dqn.pt")
    references: list[Reference] = [Minimax(), dqn]
    variants = [
        {"encoding": e, "prompting": p, "abstraction": a, "available_actions": listed}
        for e, p, a in args.variants("tictactoe")
        for listed in args.available_actions
    ]
    table = evaluate_tictactoe(
        client,
        positions,
        variants,
        references,
        lambda p, options: tictactoe_request(p, options, args.deadline_ms),
        batch_size=args.batch_size,
        retries=args.timeout_retries,
        out=args.out,
    )
    model_id = client.post("/v1/prompt", json=tictactoe_request(positions[0], {}, 1000)).json()
    seeds = ", ".join(map(str, args.env_seeds()))
    dqn_from = (
        args.dqn_path
        or f"trained for {args.dqn_frames} frames against the random opponent, seed {args.dqn_seed}"
    )
    header = (
        f"Model `{model_id['model_id']}`; {len(positions)} positions where the agent moves, from "
        f"{len(args.env_seeds()) * len(args.opponents)} games against {', '.join(args.opponents)} "
        f"(seeds {seeds}; the agent's seat plays uniformly random legal moves). Variants are "
        "encoding/prompting/abstraction/available actions listed. The DQN: "
        f"{dqn_from}. Each match figure: % of positions (95% Wilson interval).\n\n"
    )
    (args.out / "tictactoe_eval.md").write_text(header + table + "\n")
    return header + table
