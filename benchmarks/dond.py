"""Deal-or-No-Deal: how the expert does against each partner on seeded scenarios.

Plays the expert (it knows the partner's values and acceptance rule) and, for reference, a
uniformly random legal policy, against each partner, on the same seeded scenarios (seed i
for episode i, who opens drawn by the seed). The target: against the thesis's heuristic
partner the expert reaches a deal in at least 95% of 1,000 scenarios. Prints a table and
writes it into BENCHMARKS.md.

    python benchmarks/dond.py [--episodes 1000]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import get_args

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks.report import machine, update_section  # noqa: E402
from rl_trainer.dond_env import DondEnv  # noqa: E402
from rl_trainer.dond_partners import PartnerName  # noqa: E402

TARGET = 0.95


@dataclass(frozen=True)
class Row:
    partner: str
    policy: str
    deal_rate: float
    raw: float
    normalised: float
    moves: float
    seconds: float


def play(partner: PartnerName, policy: str, episodes: int) -> Row:
    env = DondEnv(partner=partner, oracle=policy == "expert")
    rng = np.random.default_rng(0)
    deals, raws, normalised, moves = [], [], [], 0
    started = time.perf_counter()
    for seed in range(episodes):
        _, info = env.reset(seed=seed)
        terminated = False
        while not terminated:
            if policy == "expert":
                action = int(info["oracle_action"])
            else:
                action = int(rng.choice(np.flatnonzero(info["action_mask"])))
            _, _, terminated, _, info = env.step(action)
            moves += 1
        deals.append(info["is_success"])
        raws.append(info["return_raw"])
        normalised.append(info["return_normalised"])
    return Row(
        partner,
        policy,
        statistics.fmean(deals),
        statistics.fmean(raws),
        statistics.fmean(normalised),
        moves / episodes,
        time.perf_counter() - started,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args()
    rows = [
        play(partner, policy, args.episodes)
        for partner in get_args(PartnerName)
        for policy in ("expert", "random legal")
    ]
    expert = next(r for r in rows if r.partner == "heuristic" and r.policy == "expert")
    lines = [
        "| partner | agent | deal rate | return (0–10) | normalised return | agent moves | time |",
        "|---|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {r.partner} | {r.policy} | {r.deal_rate:.1%} | {r.raw:.2f} | {r.normalised:.3f} "
        f"| {r.moves:.2f} | {r.seconds:.1f} s |"
        for r in rows
    ]
    verdict = "met" if expert.deal_rate >= TARGET else "NOT met"
    body = "\n".join(
        [
            f"Target: the expert reaches a deal with the thesis's heuristic partner in at least "
            f"{TARGET:.0%} of {args.episodes:,} seeded scenarios — {verdict} "
            f"({expert.deal_rate:.1%}).",
            "",
            f"Episodes {args.episodes:,} per row, on the same seeded scenarios (seed i for "
            "episode i; who opens drawn by the seed). The normalised return divides by the "
            "best deal the partner would accept or offer; the heuristic's best needs an INSIST "
            "(0.5 instead of 0.55), which the expert plans a round ahead. Against `random`, "
            "acceptance is luck: the expert asks for everything.",
            "",
            *lines,
            "",
            machine(),
            f"Command: `python benchmarks/dond.py --episodes {args.episodes}`.",
        ]
    )
    print(body)
    if not args.no_write:
        update_section(ROOT / "BENCHMARKS.md", "dond", "Deal-or-No-Deal: the expert", body)


if __name__ == "__main__":
    main()
