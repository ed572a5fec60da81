"""The shipped prompt defaults are the ones hint-eval chose (docs/hint-eval.md).

``docs/hint-eval.md`` records each domain's choice as a line
``<!-- default-options <domain>: encoding=… prompting=… abstraction=… -->`` beside the tables
that measured it. Changing a domain's ``DEFAULT_OPTIONS`` without rerunning the evaluation
(and updating that line) fails here.
"""

from __future__ import annotations

import importlib
import re
from pathlib import Path
from typing import get_args

import pytest

from hintrl_schemas import DOMAINS
from rl_trainer.algos.hint_use import HintUse
from rl_trainer.reporting import hint_use_default, hint_use_report
from rl_trainer.running.settings import prompt_options
from rl_trainer.train import TrainArgs

DOC = Path(__file__).resolve().parents[1] / "docs" / "hint-eval.md"
RECORD = re.compile(r"<!-- default-options (\w+): ([^>]*?) -->")

NOT_YET_EVALUATED = {
    "dond": "Deal-or-No-Deal has no hint-eval yet (its own issue)",
    "text": "the text domain's hint-eval ran zero-shot only (docs/text-domain.md): no choice made",
}
"""Registered domains whose defaults no evaluation has chosen yet, and why."""


def recorded() -> dict[str, dict[str, str]]:
    choices: dict[str, dict[str, str]] = {}
    for domain, pairs in RECORD.findall(DOC.read_text()):
        assert domain not in choices, f"{domain} is recorded twice in {DOC.name}"
        choices[domain] = dict(pair.split("=", 1) for pair in pairs.split())
    return choices


def shipped(domain: str) -> dict[str, str]:
    module = importlib.import_module(f"hintrl_schemas.domains.{domain}")
    return {k: str(v) for k, v in module.DEFAULT_OPTIONS.items()}


@pytest.mark.parametrize("domain", sorted(recorded()))
def test_shipped_defaults_are_the_recorded_choice(domain: str) -> None:
    assert domain in DOMAINS, f"{DOC.name} records a choice for an unknown domain {domain}"
    chosen = recorded()[domain]
    defaults = shipped(domain)
    assert {k: defaults[k] for k in chosen} == chosen, (
        f"{domain}'s DEFAULT_OPTIONS differ from the choice recorded in {DOC.name}: "
        "rerun hint-eval (selection and held-out seeds) and record the new choice"
    )
    # The server fills in what a request leaves out from the same constant.
    options = DOMAINS[domain].options_model.model_validate({})
    assert {k: str(getattr(options, k)) for k in chosen} == chosen


def test_every_registered_domain_has_an_evaluated_default() -> None:
    missing = set(DOMAINS) - set(recorded()) - set(NOT_YET_EVALUATED)
    assert not missing, f"no default-options line in {DOC.name} for {sorted(missing)}"
    assert "minigrid" in recorded()


def test_the_trainer_sends_no_options_of_its_own_by_default() -> None:
    # So a trainer's hints use the server's (the recorded) defaults unless the user sets one.
    assert prompt_options(TrainArgs()) == {}


HINT_USE_DOC = DOC.with_name("hint-use.md")
HINT_USE_RECORD = re.compile(r"<!-- default-hint-use: ([\w+]+)(?: \(decay ([\d.]+)\))? -->")


def recorded_hint_use() -> tuple[str, float]:
    """The --hint-use that docs/hint-use.md records, from its generated results section:
    the held-out seed's rule wrote it (``rl_trainer.reporting.hint_use_default``), not a
    hand."""
    text = HINT_USE_DOC.read_text()
    choices = HINT_USE_RECORD.findall(text)
    assert len(choices) == 1, f"{HINT_USE_DOC.name} must record one default-hint-use line"
    generated = text.split(hint_use_report.BEGIN, 1)[1].split(hint_use_report.END, 1)[0]
    assert HINT_USE_RECORD.search(generated), (
        f"{HINT_USE_DOC.name}'s default-hint-use line is outside its generated results: "
        "write it with python -m rl_trainer.reporting.hint_use_report (the held-out runs)"
    )
    mode, decay = choices[0]
    return str(mode), float(decay or 0.0)


def test_the_report_writes_the_line_this_test_reads() -> None:
    for mode in [*get_args(HintUse), "prior (decay 0.1)"]:
        line = hint_use_default.RECORD.format(mode=mode)
        assert HINT_USE_RECORD.fullmatch(line), line


def test_the_default_hint_use_is_the_held_out_choice() -> None:
    """docs/hint-use.md records the --hint-use default that the held-out runs chose (with
    the prior's decay, where it has one); changing TrainArgs' default without new runs (and
    a new record) fails here, and so does a record the trainer does not ship."""
    mode, decay = recorded_hint_use()
    assert mode in get_args(HintUse), f"{mode} is not a --hint-use mode"
    assert TrainArgs().hint_use == mode, (
        f"TrainArgs().hint_use is {TrainArgs().hint_use!r} but the held-out rule chose "
        f"{mode!r} ({HINT_USE_DOC.name}): ship the choice, or rerun the held-out seed"
    )
    if mode.startswith("prior"):
        assert TrainArgs().prior_decay == decay, (
            f"the prior's default --prior-decay is {TrainArgs().prior_decay}, the held-out "
            f"choice {decay}"
        )


def test_the_first_run_benchmark_times_the_readme_s_main_job() -> None:
    from benchmarks.first_run import MAIN_JOB

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    main_job = next(line for line in readme.splitlines() if "rl-trainer train" in line)
    assert main_job.split(".venv/bin/rl-trainer ", 1)[1].split() == MAIN_JOB


WEANING_RECORD = re.compile(r"<!-- default-weaning: (\w+) -->")
WEANING_DEFAULTS = {
    # what each recorded choice means for TrainArgs' defaults
    "none": {"hint_withdraw": None, "hint_probability": 1.0, "kickstart_teacher": "hint"},
}


def test_the_default_weaning_is_the_recorded_choice() -> None:
    """docs/hint-use.md records the weaning that the matched-frames screen chose (none: no
    method beat the mission-aware baseline with the hints withheld); a TrainArgs default
    changed without new runs and a new record fails here."""
    choices = WEANING_RECORD.findall(HINT_USE_DOC.read_text())
    assert len(choices) == 1, f"{HINT_USE_DOC.name} must record one default-weaning line"
    expected = WEANING_DEFAULTS[choices[0]]
    args = TrainArgs()
    assert {k: getattr(args, k) for k in expected} == expected
