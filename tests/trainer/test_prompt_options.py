"""The trainer's prompt options take the run's domain's values, refused by name otherwise."""

from __future__ import annotations

import pytest
import tyro

from hintrl_schemas import DOMAINS
from rl_trainer.resolution import resolved
from rl_trainer.running.run import train
from rl_trainer.running.settings import prompt_options
from rl_trainer.train import TrainArgs


def cli(*flags: str) -> TrainArgs:
    return tyro.cli(TrainArgs, args=list(flags))


def test_a_tictactoe_run_takes_a_tictactoe_encoding() -> None:
    args = cli("--domain", "tictactoe", "--hints", "llm", "--encoding", "matrix_numeric")
    assert prompt_options(resolved(args)) == {"encoding": "matrix_numeric"}


@pytest.mark.parametrize("domain", sorted(DOMAINS))
def test_every_domain_takes_each_of_its_own_options(domain: str) -> None:
    spec = DOMAINS[domain]
    for encoding in spec.encodings:
        for abstraction in spec.abstractions:
            args = cli("--domain", domain, "--encoding", encoding, "--abstraction", abstraction)
            assert prompt_options(resolved(args)) == {
                "encoding": encoding,
                "abstraction": abstraction,
            }


def test_a_minigrid_encoding_is_refused_for_tictactoe_with_tictactoes_values() -> None:
    args = cli("--domain", "tictactoe", "--hints", "llm", "--encoding", "relative")
    known = ", ".join(DOMAINS["tictactoe"].encodings)
    with pytest.raises(
        ValueError, match=rf"tictactoe has no encoding 'relative' \(known: {known}\)"
    ):
        resolved(args)


def test_a_foreign_abstraction_is_refused_when_the_run_starts() -> None:
    # train() resolves the arguments before it starts a server or builds an env.
    args = cli("--domain", "dond", "--hints", "llm", "--abstraction", "subgoal")
    with pytest.raises(ValueError, match=r"dond has no abstraction 'subgoal' \(known: json\)"):
        train(args)


def test_a_sweeps_plain_prompting_string_is_sent_as_its_value() -> None:
    args = TrainArgs(domain="minigrid", prompting="few_shot")  # type: ignore[arg-type]
    assert prompt_options(args) == {"prompting": "few_shot"}
