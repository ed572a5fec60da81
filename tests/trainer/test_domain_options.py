"""Each domain option is declared once, in the domain, and reaches the command line, sweep
YAML and the env under the names it always had."""

from __future__ import annotations

import dataclasses
import pickle
from pathlib import Path

import pytest
import tyro

from hintrl_schemas.registry import RegistryError
from rl_trainer.config import with_domain_options
from rl_trainer.domains import all_domains, get_domain
from rl_trainer.evaluation.cli import EvalArgs
from rl_trainer.running.settings import env_label, method_label
from rl_trainer.running.sweep import load_runs
from rl_trainer.train import TrainArgs


def test_every_domain_option_is_a_train_and_an_eval_setting() -> None:
    train = {f.name for f in dataclasses.fields(TrainArgs)}
    evaluate = {f.name for f in dataclasses.fields(EvalArgs)}
    for domain in all_domains():
        assert {f.name for f in dataclasses.fields(domain.env_options)} <= train
        assert {f.name for f in dataclasses.fields(domain.eval_options)} <= evaluate


def test_the_flags_keep_their_names_and_reach_the_env_options() -> None:
    flags = ["--mission-tokens", "--observation", "full", "--opponent", "minimax"]
    args = tyro.cli(TrainArgs, args=[*flags, "--seat", "first"])
    minigrid = get_domain("minigrid").options_from(args)
    tictactoe = get_domain("tictactoe").options_from(args)
    assert (minigrid.mission_tokens, minigrid.observation) == (True, "full")
    assert (tictactoe.opponent, tictactoe.seat) == ("minimax", "first")
    assert method_label(args) == "baseline +text"
    assert env_label(dataclasses.replace(args, domain="tictactoe")) == "tictactoe_v3-vs-minimax"


def test_hint_eval_flags_keep_their_names() -> None:
    args = tyro.cli(
        EvalArgs, args=["--domain", "dond", "--dond-contexts", "3", "--opponents", "random"]
    )
    dond = get_domain("dond").options_from(args, get_domain("dond").eval_options)
    tictactoe = get_domain("tictactoe").options_from(args, get_domain("tictactoe").eval_options)
    assert (args.domain, dond.dond_contexts, tictactoe.opponents) == ("dond", 3, ("random",))


def test_a_sweep_sets_a_domain_option_by_its_name(tmp_path: Path) -> None:
    config = tmp_path / "sweep.yaml"
    config.write_text(
        "domain: tictactoe\nopponent: heuristic\nmethods:\n  - {name: base, hints: none}\n"
    )
    [(args, _)], _ = load_runs(config)
    assert get_domain("tictactoe").options_from(args).opponent == "heuristic"


def test_the_settings_pickle_as_sweeps_and_ray_send_them() -> None:
    args = dataclasses.replace(TrainArgs(), seeds=(3,))
    assert pickle.loads(pickle.dumps(args)) == args


def test_an_option_that_clashes_with_a_core_setting_is_refused() -> None:
    @dataclasses.dataclass
    class Settings:
        opponent: str = "x"  # tictactoe's option

    with pytest.raises(RegistryError, match="opponent"):
        with_domain_options(Settings)
