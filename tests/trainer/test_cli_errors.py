"""Bad input on the command line: one line on stderr, exit status 2, nothing started."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from rl_trainer.cli import main

Cli = Callable[..., str]


def fails(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    """Runs ``rl-trainer ARGV`` in this process; returns the one line it printed."""
    monkeypatch.setattr(sys, "argv", ["rl-trainer", *argv])
    with pytest.raises(SystemExit) as exit_:
        main()
    assert exit_.value.code == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("rl-trainer: error: ")
    return lines[0]


@pytest.fixture
def cli(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> Cli:
    def run(*argv: str) -> str:
        return fails(monkeypatch, capsys, *argv)

    monkeypatch.chdir(tmp_path)  # a run that did start would leave runs/ here
    return run


def test_an_env_no_domain_owns(cli: Cli) -> None:
    line = cli("train", "--env", "Nope-v0")
    assert "env 'Nope-v0' belongs to none of the domains" in line


def test_an_env_id_the_domain_does_not_know(cli: Cli) -> None:
    line = cli("train", "--env", "BabyAI-GoToNowhere-v0")
    assert "unknown env 'BabyAI-GoToNowhere-v0' for domain minigrid" in line


def test_an_env_of_another_domain(cli: Cli) -> None:
    assert "domain tictactoe has no env 'BabyAI-GoToObj-v0'" in cli(
        "train", "--domain", "tictactoe", "--env", "BabyAI-GoToObj-v0"
    )


def test_an_unknown_domain(cli: Cli) -> None:
    assert "unknown domain 'chess' (known: minigrid, dond, text, tictactoe)" in cli(
        "train", "--domain", "chess"
    )


def test_an_unknown_prompt_option(cli: Cli) -> None:
    assert "domain minigrid has no encoding 'braille'" in cli("train", "--encoding", "braille")


def test_a_missing_adapter_folder(cli: Cli, tmp_path: Path) -> None:
    missing = tmp_path / "no-adapter"
    line = cli("train", "--hints", "llm", "--adapter", str(missing))
    assert line.endswith(f"--adapter {missing}: no such folder")


@pytest.mark.parametrize("url", ["localhost:8000", "http://", "http://h:port", "ftp://h"])
def test_a_malformed_server_url(cli: Cli, url: str) -> None:
    assert f"--server {url!r} is not a hint server URL" in cli(
        "train", "--hints", "llm", "--server", url
    )


def test_a_yaml_key_a_sweep_does_not_know(cli: Cli, tmp_path: Path) -> None:
    config = tmp_path / "sweep.yaml"
    config.write_text("frames: 512\nlearning_rat: 0.001\n")
    assert f"{config}: unknown settings ['learning_rat']" in cli("sweep", str(config))


def test_an_unknown_method_in_a_sweep(cli: Cli, tmp_path: Path) -> None:
    config = tmp_path / "sweep.yaml"
    config.write_text("frames: 512\nmethods:\n  - {name: mine, algo: sac}\n")
    line = cli("sweep", str(config))
    assert f"{config}: method mine: --algo 'sac' is not one of ppo, a2c, dqn, reinforce" in line


def test_an_unknown_env_in_a_sweep(cli: Cli, tmp_path: Path) -> None:
    config = tmp_path / "sweep.yaml"
    config.write_text("frames: 512\nenvs: [BabyAI-GoToObj-v0, BabyAI-Nope-v0]\n")
    assert "env BabyAI-Nope-v0: unknown env 'BabyAI-Nope-v0'" in cli("sweep", str(config))


def test_a_sweep_config_that_is_not_there(cli: Cli, tmp_path: Path) -> None:
    assert "no such sweep config" in cli("sweep", str(tmp_path / "nope.yaml"))


def test_an_unknown_algorithm_on_the_command_line(cli: Cli) -> None:
    assert "--algo 'sac' is not one of ppo, a2c, dqn, reinforce" in cli("train", "--algo", "sac")


def test_an_unknown_choice_given_with_an_equals_sign(cli: Cli) -> None:
    line = cli("train", "--hint-use=teacher")
    assert "--hint-use 'teacher' is not one of observation, prior, kickstart" in line


def test_an_unknown_choice_spelt_with_underscores(cli: Cli) -> None:
    assert "--hint-use 'teacher' is not one of" in cli("train", "--hint_use", "teacher")


def test_a_negative_checkpoint_interval(cli: Cli) -> None:
    assert "--checkpoint-every -5 is below 0" in cli("train", "--checkpoint-every", "-5")


def test_none_is_a_choice_of_an_optional_flag() -> None:
    from rl_trainer.usage import check_choice_flags

    check_choice_flags(["train", "--prompting", "None"])  # tyro's spelling of unset


def test_a_student_on_a_server_someone_else_runs(cli: Cli) -> None:
    line = cli("train", "--hints", "llm", "--student", "--server", "http://127.0.0.1:8000")
    assert "--student is for the hint server the trainer starts" in line
    assert "HINT_STUDENT=1" in line


def test_a_student_for_hints_that_are_not_the_llms(cli: Cli) -> None:
    assert "--student is for --hints llm" in cli("train", "--hints", "oracle", "--student")
    assert "not --hints none" in cli("train", "--student")


def test_a_student_confidence_without_a_student_or_out_of_range(cli: Cli) -> None:
    line = cli("train", "--hints", "llm", "--student-min-confidence", "0.8")
    assert "--student-min-confidence is for --student" in line
    line = cli("train", "--hints", "llm", "--student", "--student-min-confidence", "1.5")
    assert "--student-min-confidence 1.5 is not in [0, 1]" in line


def test_a_confidence_gate_for_hints_that_are_not_the_llms_or_out_of_range(cli: Cli) -> None:
    line = cli("train", "--hints", "oracle", "--min-confidence", "0.8")
    assert "--min-confidence is for --hints llm, not --hints oracle" in line
    line = cli("train", "--hints", "llm", "--min-confidence", "1.5")
    assert "--min-confidence 1.5 is not in [0, 1]" in line


def test_a_negative_number_of_states_to_save(cli: Cli) -> None:
    line = cli("train", "--save-states", "-5")
    assert "--save-states -5: a number of states, 0 for none" in line


def test_a_sweep_with_a_student_and_a_server_of_its_own(cli: Cli, tmp_path: Path) -> None:
    config = tmp_path / "sweep.yaml"
    config.write_text(
        "frames: 512\nserver: http://127.0.0.1:8000\n"
        "methods:\n  - {name: llm student, hints: llm, student: true}\n"
    )
    line = cli("sweep", str(config))
    assert f"{config}: method llm student" in line
    assert "HINT_STUDENT=1" in line


# Flags the run would ignore ------------------------------------------------------------------


def test_a_hint_use_mode_without_hints(cli: Cli) -> None:
    line = cli("train", "--hints", "none", "--hint-use", "prior")
    assert "--hint-use prior takes hints: --hints none trains the baseline" in line


def test_prior_settings_for_a_mode_without_the_prior(cli: Cli) -> None:
    line = cli("train", "--hints", "oracle", "--prior-decay", "0.1", "--prior-floor", "0")
    assert "--prior-decay, --prior-floor: for --hint-use prior, not observation" in line
    line = cli("train", "--hints", "oracle", "--hint-use", "kickstart", "--prior-speed", "5")
    assert "--prior-speed: for --hint-use prior, not kickstart" in line


def test_a_decay_unit_without_a_decay(cli: Cli) -> None:
    line = cli("train", "--hints", "oracle", "--hint-use", "prior", "--prior-decay-unit", "hinted")
    assert "--prior-decay-unit: for a --prior-decay above 0" in line


def test_kickstart_settings_for_a_mode_without_the_kickstart(cli: Cli) -> None:
    line = cli("train", "--hints", "oracle", "--hint-use", "prior", "--kickstart-weight", "2")
    assert "--kickstart-weight: for --hint-use kickstart, not prior" in line


def test_another_domains_option(cli: Cli) -> None:
    line = cli("train", "--env", "BabyAI-GoToObj-v0", "--opponent", "self")
    assert "--opponent: not an option of domain minigrid" in line


def test_the_hint_input_of_a_masked_domain(cli: Cli) -> None:
    line = cli("train", "--domain", "tictactoe", "--hint-input", "embedding")
    assert "--hint-input embedding: domain tictactoe takes the flat input only" in line


def test_maskable_ppo_takes_its_steps_per_update_from_ppo_steps() -> None:
    from rl_trainer.algos.models import build_model
    from rl_trainer.running.parts import make_vec_env
    from rl_trainer.train import TrainArgs

    args = TrainArgs(domain="tictactoe", ppo_steps=32, n_envs=2, frames=64)
    venv = make_vec_env(args, 0, oracle=False)
    try:
        model = build_model(args, venv, 0, Path("unused-tb"))
        assert model.n_steps == 32
    finally:
        venv.close()
