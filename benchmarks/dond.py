"""Deal-or-No-Deal: how the expert does against each partner, and what its hints do for
MaskablePPO.

1. Plays the expert (it knows the partner's values and acceptance rule) and, for
   reference, a uniformly random legal policy, against each partner, on the same seeded
   scenarios (seed i for episode i, who opens drawn by the seed). The target: against the
   thesis's heuristic partner the expert reaches a deal in at least 95% of 1,000 scenarios.
2. Trains sb3-contrib's MaskablePPO against a partner (``--env``: the value-aware one by
   default; the thesis's heuristic can be exploited, see ``references``) with the thesis's network
   and step size (one hidden layer of 64, lr 3e-4, 128 steps × 8 envs per update, minibatch
   64, 4 epochs): the baseline, expert hints (structured, the thesis's 10 features; and
   one-hot over the 129 actions), the noisy expert (q = 0.2) and random hints, every step,
   over seeds. The target: expert hints learn a higher return than the baseline.

Prints the tables and writes them into BENCHMARKS.md.

    python benchmarks/dond.py [--episodes 1000] [--frames 40000] [--seeds 0 1]
"""

from __future__ import annotations

import argparse
import concurrent.futures
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import get_args

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks.report import machine, update_section  # noqa: E402
from rl_trainer.domains.dond.partners import PartnerName  # noqa: E402
from rl_trainer.domains.dond.references import EXPERT, EXPLOIT, RANDOM, play  # noqa: E402

TARGET = 0.95


@dataclass(frozen=True)
class Method:
    label: str
    hints: str
    encoding: str = "structured"


METHODS = (
    Method("baseline", "none"),
    Method("expert (structured)", "expert"),
    Method("expert (one-hot)", "expert", "onehot"),
    Method("noisy expert q=0.2", "noisy"),
    Method("random", "random"),
)


@dataclass(frozen=True)
class Run:
    method: str
    seed: int
    curve: list[float]
    """The 100-episode rolling return at each tenth of the frames."""
    deal_rate: float
    normalised: float
    followed: float | None
    seconds: float


def train(method: Method, seed: int, frames: int, env_id: str) -> Run:
    import torch
    from sb3_contrib import MaskablePPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecMonitor

    from rl_trainer.core.hint_sources import (
        HintProvider,
        NoisyOracleHints,
        OracleHints,
        RandomHints,
    )
    from rl_trainer.core.wrappers import HintObservation
    from rl_trainer.domains import get_domain

    torch.set_num_threads(1)
    domain = get_domain("dond")
    oracle = method.hints in ("expert", "noisy")
    venv: VecEnv = DummyVecEnv([lambda: domain.make_env(env_id, oracle=oracle)] * 8)
    venv.seed(seed)
    provider: HintProvider | None = {
        "none": None,
        "expert": OracleHints(domain.actions),
        "noisy": NoisyOracleHints(domain.actions, 0.2, seed),
        "random": RandomHints(domain.actions, seed),
    }[method.hints]
    if provider is not None:
        venv = HintObservation(venv, provider, encoding=method.encoding, domain=domain)
    venv = VecMonitor(venv)
    episodes: list[tuple[int, float, bool, float, float | None]] = []

    class Record(BaseCallback):
        def _on_step(self) -> bool:
            for info in self.locals["infos"]:
                if "episode" in info:
                    followed = (info.get("hint_episode") or {}).get("followed")
                    episodes.append(
                        (
                            self.num_timesteps,
                            float(info["episode"]["r"]),
                            bool(info["is_success"]),
                            float(info["return_normalised"]),
                            followed,
                        )
                    )
            return True

    model = MaskablePPO(
        "MultiInputPolicy",
        venv,
        learning_rate=3e-4,
        n_steps=128,
        batch_size=64,
        n_epochs=4,
        gamma=0.99,
        gae_lambda=0.95,
        clip_range=0.2,
        ent_coef=0.0,
        max_grad_norm=0.5,
        policy_kwargs={"features_extractor_class": domain.features_extractor(), "net_arch": [64]},
        seed=seed,
        device="cpu",
        verbose=0,
    )
    started = time.perf_counter()
    model.learn(frames, callback=Record())
    seconds = time.perf_counter() - started
    venv.close()
    curve = []
    for tenth in range(1, 11):
        seen = [e for e in episodes if e[0] <= frames * tenth / 10][-100:]
        curve.append(statistics.fmean(e[1] for e in seen) if seen else 0.0)
    last = episodes[-100:]
    followed = [e[4] for e in last if e[4] is not None]
    return Run(
        method.label,
        seed,
        curve,
        statistics.fmean(e[2] for e in last),
        statistics.fmean(e[3] for e in last),
        statistics.fmean(followed) if followed else None,
        seconds,
    )


def _train(job: tuple[Method, int, int, str]) -> Run:
    return train(*job)


def _mean_sd(values: list[float]) -> str:
    sd = statistics.stdev(values) if len(values) > 1 else 0.0
    return f"{statistics.fmean(values):.2f} ± {sd:.2f}"


MIN_SEEDS = 3
"""Seeds per method below which a difference is not judged against the seeds' spread."""


def training_target(runs: list[Run], frames: int) -> str:
    """Whether the structured expert's final return beats the baseline's by more than the
    larger of the two seeds' standard deviations; with fewer than ``MIN_SEEDS`` seeds each,
    not judged (two seeds cannot tell a difference from their spread)."""
    head = (
        "Target: MaskablePPO with expert hints learns a higher return than the baseline, "
        "beyond the seeds' spread"
    )
    finals = {
        method: [r.curve[9] for r in runs if r.method == method]
        for method in ("baseline", "expert (structured)")
    }
    base, hinted = finals["baseline"], finals["expert (structured)"]
    if not base or not hinted:
        return "Target: not measured here (run the baseline and the structured expert)."
    figures = f"{_mean_sd(hinted)} against {_mean_sd(base)} after {frames:,} frames"
    seeds = min(len(base), len(hinted))
    if seeds < MIN_SEEDS:
        return f"{head} — not judged: {figures}, on {seeds} seeds (at least {MIN_SEEDS} needed)."
    spread = max(statistics.stdev(base), statistics.stdev(hinted))
    met = statistics.fmean(hinted) - statistics.fmean(base) > spread
    verdict = "met" if met else "NOT met (inside the seeds' spread)"
    return f"{head} — {verdict}: {figures}, {seeds} seeds."


def training_table(runs: list[Run], frames: int) -> list[str]:
    lines = [
        f"| hints | return at {frames // 5:,} | at {frames // 2:,} | final (last 100 episodes) "
        "| deal rate | normalised | hint followed | time per run |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for method in METHODS:
        mine = [r for r in runs if r.method == method.label]
        if not mine:
            continue
        followed = [r.followed for r in mine if r.followed is not None]
        lines.append(
            f"| {method.label} | {_mean_sd([r.curve[1] for r in mine])} "
            f"| {_mean_sd([r.curve[4] for r in mine])} | {_mean_sd([r.curve[9] for r in mine])} "
            f"| {statistics.fmean(r.deal_rate for r in mine):.1%} "
            f"| {statistics.fmean(r.normalised for r in mine):.3f} "
            f"| {f'{statistics.fmean(followed):.1%}' if followed else '—'} "
            f"| {statistics.fmean(r.seconds for r in mine):.0f} s |"
        )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--frames", type=int, default=40_000, help="per training run; 0: none")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument(
        "--methods",
        nargs="+",
        default=[m.label for m in METHODS],
        choices=[m.label for m in METHODS],
        help="which hint sources to train with",
    )
    parser.add_argument("--env", default="DoND-value-aware-v0", help="the training partner")
    parser.add_argument("--processes", type=int, default=2, help="training runs at once")
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args()
    rows = [
        play(partner, policy, args.episodes)
        for partner in get_args(PartnerName)
        for policy in (EXPERT, EXPLOIT, RANDOM)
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
            "best deal the partner would accept or offer within the episode's turns (who "
            "opens decides whether its last answer comes with 1 turn left or 2, where a "
            f"bargainer asks more). `{EXPLOIT}` asks for everything, then takes the "
            "partner's counter-offer: against the thesis's heuristic that is (1, 1, 1), "
            "whatever its values. The heuristic's best needs an INSIST "
            "(0.5 instead of 0.55), which the expert plans a round ahead. Against `random`, "
            "acceptance is luck: the expert asks for everything.",
            "",
            *lines,
            "",
        ]
    )
    if args.frames:
        jobs = [
            (m, s, args.frames, args.env)
            for m in METHODS
            if m.label in args.methods
            for s in args.seeds
        ]
        with concurrent.futures.ProcessPoolExecutor(args.processes) as pool:
            runs = list(pool.map(_train, jobs))
        target = training_target(runs, args.frames)
        body += "\n\n" + "\n".join(
            [
                f"### MaskablePPO on {args.env}",
                "",
                target,
                "",
                f"{args.frames:,} frames per run, seeds {', '.join(map(str, args.seeds))} "
                "(mean ± sd over seeds); a hint at every step; the return is the 100-episode "
                "rolling mean of the raw return (0–10) while training, the deal rate and the "
                "normalised return over the last 100 episodes, and the share of an episode's "
                "hinted steps that followed the hint.",
                "",
                *training_table(runs, args.frames),
            ]
        )
    body += "\n\n" + machine() + "\n"
    body += (
        f"Command: `python benchmarks/dond.py --episodes {args.episodes} --frames {args.frames}"
        f" --env {args.env}"
        f" --seeds {' '.join(map(str, args.seeds))} --methods "
        + " ".join(f"'{m}'" for m in args.methods)
        + "`."
    )
    print(body)
    if not args.no_write:
        update_section(ROOT / "BENCHMARKS.md", "dond", "Deal-or-No-Deal: the expert", body)


if __name__ == "__main__":
    main()
