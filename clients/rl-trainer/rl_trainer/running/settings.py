"""What a run's settings mean beyond the run itself: its method label, its folder, the
config it records (without secrets), whether a folder holds it finished, and where its
LLM hints come from."""

from __future__ import annotations

import json
import platform
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

from hintrl_schemas import Prompting
from rl_trainer.core.saved_states import STATES_FILE
from rl_trainer.resolution import domain_of, resolved
from rl_trainer.running import checkpoints
from rl_trainer.train import TrainArgs

ServerURLs = str | tuple[str, ...] | None
"""One hint server's URL, several (round robin), or none."""
POLICY_FILE = "policy.pt"
"""The masked DQN's greedy policy, in its run's folder (``GreedyPolicy.load``)."""

CHEAP_SOURCES = ("oracle", "noisy", "random")
"""Hint sources cheap enough to evaluate with the hints shown as well as withheld."""


def method_label(args: TrainArgs) -> str:
    if args.name:
        return args.name
    label = "baseline" if args.hints == "none" else f"{args.hints} f={args.hint_every}"
    if args.hints != "none":
        label += "" if args.schedule == "fixed" else f" {args.schedule}"
        label += " aligned" if args.cadence == "aligned" else ""
        label += "" if args.hint_probability == 1 else f" p={args.hint_probability}"
    if args.hints == "noisy":
        label += f" q={args.noise}"
    if args.hints != "none" and args.hint_encoding != "onehot":
        label += f" {args.hint_encoding}"
    if args.hints != "none" and args.hint_use != "observation":
        label += f" {args.hint_use}"
        if args.hint_use.startswith("prior") and args.prior_decay > 0:
            label += f" d={args.prior_decay:g}"
        if args.hint_use.startswith("prior") and args.prior_floor is not None:
            label += f" floor={args.prior_floor:g}"
    if args.hints == "llm" and args.min_confidence is not None:  # fewer hints shown
        label += f" conf={args.min_confidence:g}"
    if args.student:  # another hint source: its runs must not share a folder with the LLM's
        label += " student"
        if args.student_min_confidence is not None:
            label += f" c={args.student_min_confidence}"
    domain = domain_of(args)
    return label + domain.method_label(domain.options_from(args))


def opponent_of(args: TrainArgs) -> str | None:
    """A two-player game's opponent (its domain's ``opponent`` option); None otherwise."""
    opponent = getattr(domain_of(args).options_from(args), "opponent", None)
    return None if opponent is None else str(opponent)


def has_opponent(args: TrainArgs) -> bool:
    return opponent_of(args) is not None


def env_label(args: TrainArgs) -> str:
    """The env id, and the opponent where the domain has one: runs group by it."""
    env = str(resolved(args).env)
    return f"{env}-vs-{opponent_of(args)}" if has_opponent(args) else env


def run_dir_for(args: TrainArgs, seed: int) -> Path:
    slug = method_label(args).replace(" ", "_").replace("=", "").replace("+", "")
    return args.out / env_label(args) / f"{args.algo}-{slug}" / f"seed{seed}"


def server_urls(args: TrainArgs) -> tuple[str, ...]:
    """The servers named, as a tuple (a sweep's YAML or override may give one string)."""
    given: Any = args.server
    if not given:
        return ()
    return (given,) if isinstance(given, str) else tuple(given)


def starts_local_server(args: TrainArgs) -> bool:
    return args.hints == "llm" and not server_urls(args)


def prompt_options(args: TrainArgs) -> dict[str, str]:
    """The prompt options the user set; the server's domain defaults apply to the rest."""
    given = {  # a sweep's YAML gives plain strings
        "encoding": args.encoding,
        "prompting": None if args.prompting is None else Prompting(args.prompting).value,
        "abstraction": args.abstraction,
    }
    return {k: v for k, v in given.items() if v is not None}


SECRET_SETTINGS = frozenset({"api_key"})
"""Settings no file may hold (config.json, summary.json and checkpoints are kept, and
summaries are committed)."""


def run_config(args: TrainArgs, seed: int) -> dict[str, Any]:
    """The run's settings as JSON's values, as config.json, summary.json and its checkpoints
    keep them: without ``SECRET_SETTINGS`` or any other secret (a pydantic ``SecretStr``)."""
    from pydantic import SecretStr

    args = resolved(args)
    settings = {
        k: v
        for k, v in asdict(replace(args, seeds=(seed,))).items()
        if k not in SECRET_SETTINGS and not isinstance(v, SecretStr)
    }
    config = {**settings, "out": str(args.out), "seed": seed, "method": method_label(args)}
    config["python"] = platform.python_version()
    plain: dict[str, Any] = json.loads(json.dumps(config, default=str))
    return plain


BEFORE_A_SETTING = {"prior_decay_unit": "hinted"}
"""What a run saved before a setting existed ran at, where that is not today's default:
--prior-decay counted hinted steps until --prior-decay-unit came, with frames its default."""


def default_settings() -> dict[str, Any]:
    """Every setting's default, as a run's config keeps it: what a run saved before a
    setting existed ran at (``BEFORE_A_SETTING`` where that differs)."""
    return run_config(TrainArgs(), 0) | BEFORE_A_SETTING


def finished_run(run_dir: Path, config: dict[str, Any]) -> tuple[dict[str, Any] | None, str]:
    """The summary of the run that finished in ``run_dir`` with ``config``'s settings, the
    notion of "finished" that ``--resume`` and a sweep share (``checkpoints.recorded``), and
    a note to print after it; ``checkpoints.OtherSettings`` (a usage error) when the
    folder's results are of other settings: nothing is touched."""
    summary, note = checkpoints.recorded(run_dir, config, default_settings())
    if summary is not None and config.get("save_states") and not (run_dir / STATES_FILE).exists():
        # The sample is a by-product, so the run stands; but the user asked for a file that
        # this folder will never get, and must hear so.
        missing = f"no {STATES_FILE}: it finished before --save-states; another --out runs it"
        note = f"{note}; {missing}" if note else missing
    return summary, f" ({note})" if note else ""
