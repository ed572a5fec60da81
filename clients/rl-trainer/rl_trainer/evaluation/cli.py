"""``hint-eval``: how good are the server's hints? (the thesis's RQ1)

Asks the server for hints in each (encoding × prompting × abstraction) variant on states
of the domain where a reference policy's action is known, and compares them; the domain's
evaluator (``TrainerDomain.evaluator``) chooses the states, the reference and the tables:
Minigrid the BabyAI bot's states (``rl_trainer.domains.minigrid.evaluate``), TicTacToe games
against minimax and a trained DQN (``rl_trainer.domains.tictactoe.evaluate``), DoND the
expert on its curated dataset (``rl_trainer.domains.dond.evaluate``). Writes its tables and
CSV files under ``--out`` and prints the tables. Without ``--server`` it starts a local hint
server. With ``--states`` it scores the states a learning agent visited instead
(``rl_trainer.evaluation.states``).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import httpx
import tyro

from hintrl_schemas import DOMAINS, Prompting
from rl_trainer.config import foreign_options, with_domain_options
from rl_trainer.core.hint_source_options import HintSourceOptions
from rl_trainer.core.local_server import local_hint_server, local_server_args
from rl_trainer.domains import DEFAULT_DOMAIN, all_domains, get_domain


@dataclass
class EvalArgs(HintSourceOptions):
    """Hint quality against a reference policy (for minigrid: the BabyAI bot), per prompt
    variant. --history, --backend and --adapter are train's (HintSourceOptions); the
    deadline, the server and the output folder differ from train's on purpose (see there)."""

    envs: tuple[str, ...] = ()
    """Env ids of the domain; unset: the domain's own (minigrid: BabyAI's GoToObj, OpenDoor
    and PickupLoc)."""
    episodes: int = 2
    """Bot episodes per env, with seeds 0, 1, ... (ignored when --seeds is given)."""
    seeds: tuple[int, ...] | None = None
    """Explicit env seeds, one bot episode each: select a variant on some seeds and report
    it on others."""
    max_states: int = 8
    """States per episode at most (the first ones the bot visits)."""
    encodings: tuple[str, ...] | None = None
    """State encodings to try; unset: every one the domain supports."""
    promptings: tuple[Prompting, ...] | None = None
    """Promptings to try; unset: every one."""
    abstractions: tuple[str, ...] | None = None
    """Output abstractions to try; unset: every one the domain supports."""
    batch_size: int = 8
    """Requests per POST /v1/hints."""
    deadline_ms: int = 60_000
    """Per hint; generous, since quality is measured here, not speed."""
    timeout_retries: int = 5
    """Times a hint that timed out is asked for again (its computation fills the cache)."""
    server: str | None = None
    """Base URL of a hint server; unset starts a local one."""
    states: tuple[Path, ...] = ()
    """Score the hints on states a learning agent visited instead of the reference
    policy's: ``rl-trainer train --save-states`` files (states.jsonl, or the run folders
    holding them), against the oracle's action saved with each, by level and by stage of
    the run, beside always the commonest oracle action, with the model's confidence and the
    coverage–precision curve of the confidence gate (docs/hint-eval.md). The prompt options
    are each request's own unless --encodings, --promptings or --abstractions are given."""
    calibrate_states: tuple[Path, ...] = ()
    """With --states: saved states of other runs (selection seeds) on which the gate's
    threshold (the server's and the trainer's --min-confidence) is chosen, the least that
    reaches --target-precision there; --states, held out, confirms it."""
    target_precision: float = 0.95
    """With --calibrate-states: the agreement the answered hints must reach."""
    min_answered: int = 20
    """With --calibrate-states: the fewest selection states a threshold must answer for its
    precision to count (one right answer is 100%)."""
    out: Path = Path("runs/hint-eval")
    domain: str = DEFAULT_DOMAIN
    """minigrid (against the BabyAI bot on --envs), tictactoe (against minimax and a
    trained DQN, in games against --opponents), dond (against the expert on the dataset) or
    text (against the oracle's next command on --envs, e.g. textworld:DIR)."""

    def env_seeds(self) -> tuple[int, ...]:
        return self.seeds if self.seeds is not None else tuple(range(self.episodes))

    def variants(self, domain: str) -> list[tuple[str, str, str]]:
        """(encoding, prompting, abstraction) for every variant asked for, checked against
        what the domain supports so a typo fails before any model time is spent."""
        spec = DOMAINS[domain]
        encodings = self.encodings or spec.encodings
        abstractions = self.abstractions or spec.abstractions
        for asked, supported, what in (
            (encodings, spec.encodings, "encoding"),
            (abstractions, spec.abstractions, "abstraction"),
        ):
            unknown = sorted(set(asked) - set(supported))
            if unknown:
                raise SystemExit(f"{domain} has no {what} {unknown}; it has {list(supported)}")
        promptings = [p.value for p in self.promptings or Prompting]
        return list(itertools.product(encodings, promptings, abstractions))


if not TYPE_CHECKING:  # each registered domain's eval_options, as fields of the same names
    EvalArgs = with_domain_options(EvalArgs, lambda domain: domain.eval_options)


def run(args: EvalArgs) -> str:
    """The domain's evaluation (``TrainerDomain.evaluator``), at the server."""
    if args.states:  # any domain's saved states: their requests name it
        from rl_trainer.evaluation import states

        return _at_server(args, states.run)
    if args.calibrate_states:
        raise SystemExit("hint-eval: --calibrate-states is for --states")
    if not 0 <= args.target_precision <= 1 or args.min_answered < 1:
        raise SystemExit("hint-eval: --target-precision is in [0, 1], --min-answered at least 1")
    try:
        domain = get_domain(args.domain)
    except ValueError as error:
        raise SystemExit(f"hint-eval: {error}") from None
    foreign = foreign_options(args, domain, lambda d: d.eval_options)
    if foreign:
        flags = ", ".join(f"--{name.replace('_', '-')}" for name in foreign)
        raise SystemExit(f"hint-eval: {flags} is not an option of domain {domain.name}")
    evaluation = domain.evaluation()
    if evaluation is None:
        evaluated = [d.name for d in all_domains() if d.evaluator is not None]
        raise SystemExit(f"hint-eval knows {sorted(evaluated)}, not {args.domain!r}")
    return _at_server(args, evaluation)


def _at_server(args: EvalArgs, work: Callable[[httpx.Client, EvalArgs], str]) -> str:
    """``work`` with a client of ``--server``, or of a local server started for it."""
    timeout = args.deadline_ms / 1000 + 30
    if args.server is not None:
        with httpx.Client(base_url=args.server, timeout=timeout) as client:
            return work(client, args)
    with (
        local_hint_server(local_server_args(args.backend, adapter=args.adapter)) as url,
        httpx.Client(base_url=url, timeout=timeout) as client,
    ):
        return work(client, args)


def main() -> None:
    print(run(tyro.cli(EvalArgs)))
