"""The examples in the modules' docstrings still run."""

from __future__ import annotations

import doctest
from types import ModuleType

import pytest

import hint_server.backends.openai
import hint_server.domains.minigrid
import hint_server.domains.tictactoe
import hint_server.gate
import hintrl_schemas.domains.minigrid
import hintrl_schemas.domains.tictactoe
import rl_trainer.core.hint_quality
import rl_trainer.core.saved_states
import rl_trainer.domains.base
import rl_trainer.domains.minigrid
import rl_trainer.domains.tictactoe
import rl_trainer.domains.tictactoe.env
import rl_trainer.reporting.groups
import rl_trainer.running.runlog


@pytest.mark.parametrize(
    "module",
    [
        hintrl_schemas.domains.minigrid,
        hint_server.domains.minigrid,
        hint_server.domains.tictactoe,
        hintrl_schemas.domains.tictactoe,
        hint_server.backends.openai,
        hint_server.gate,
        rl_trainer.core.saved_states,
        rl_trainer.domains.base,
        rl_trainer.domains.minigrid,
        rl_trainer.domains.tictactoe,
        rl_trainer.core.hint_quality,
        rl_trainer.domains.tictactoe.env,
        rl_trainer.reporting.groups,
        rl_trainer.running.runlog,
    ],
    ids=lambda m: m.__name__,
)
def test_docstring_examples(module: ModuleType) -> None:
    result = doctest.testmod(module)
    assert result.attempted > 0
    assert result.failed == 0
