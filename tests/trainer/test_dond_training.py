"""DoND on the trainer's CLI and in training: the structured hint encoding, the hint's
confidence in its features, masked REINFORCE."""

from __future__ import annotations

import pytest
import tyro

from rl_trainer.train import TrainArgs, resolved


def test_structured_hint_encoding_is_accepted_on_the_cli_for_dond() -> None:
    args = tyro.cli(TrainArgs, args=["--domain", "dond", "--hint-encoding", "structured"])
    assert resolved(args).hint_encoding == "structured"
    by_env = tyro.cli(TrainArgs, args=["--env", "DoND-random-v0", "--hint-encoding", "index"])
    assert resolved(by_env).domain == "dond"


@pytest.mark.parametrize("domain", ["minigrid", "tictactoe"])
def test_a_domain_without_structured_hints_refuses_them_by_name(domain: str) -> None:
    args = tyro.cli(TrainArgs, args=["--domain", domain, "--hint-encoding", "structured"])
    with pytest.raises(ValueError, match=rf"{domain} has no hint encoding 'structured'.*onehot"):
        resolved(args)
