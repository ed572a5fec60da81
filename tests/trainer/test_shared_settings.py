"""rl-trainer train and hint-eval declare the settings they share once."""

from __future__ import annotations

import inspect

import pytest

from rl_trainer.core.hint_source_options import HintSourceOptions
from rl_trainer.evaluation.cli import EvalArgs
from rl_trainer.train import TrainArgs


def declared_by(cls: type, name: str) -> type:
    """The class of ``cls``'s hierarchy whose own body declares the field ``name``."""
    return next(c for c in cls.__mro__ if name in inspect.get_annotations(c))


@pytest.mark.parametrize("name", ["history", "backend", "adapter"])
def test_train_and_hint_eval_take_the_same_field_from_one_declaration(name: str) -> None:
    assert declared_by(TrainArgs, name) is HintSourceOptions
    assert declared_by(EvalArgs, name) is HintSourceOptions
