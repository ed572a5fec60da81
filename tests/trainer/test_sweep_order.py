"""The order a sweep runs its grid in, and which methods belong to which envs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rl_trainer.running.settings import run_dir_for
from rl_trainer.running.sweep import SweepConfigError, load_runs, pending, seeds_first
from rl_trainer.train import TrainArgs


def test_a_sweep_runs_every_first_seed_before_any_second() -> None:
    runs = [(TrainArgs(name=m), s) for m in ("a", "b") for s in (0, 1)]
    assert [(a.name, s) for a, s in seeds_first(runs)] == [("a", 0), ("b", 0), ("a", 1), ("b", 1)]


def test_a_resumed_sweep_still_runs_the_first_seed_first(tmp_path: Path) -> None:
    """With a's first seed done, b's first seed still comes before a's second (ranking
    what was left put seed 1 first: it was the first seed left)."""
    from rl_trainer.running.sweep import run_order

    runs = [(TrainArgs(name=m, out=tmp_path), s) for m in ("a", "b") for s in (0, 1)]
    done = run_dir_for(runs[0][0], 0)
    done.mkdir(parents=True)
    (done / "summary.json").write_text(json.dumps({"frames": runs[0][0].frames}))
    assert [(a.name, s) for a, s in run_order(runs)] == [("b", 0), ("a", 1), ("b", 1)]


def test_a_method_may_belong_to_some_envs_only(tmp_path: Path) -> None:
    config = tmp_path / "grid.yaml"
    config.write_text(
        "seeds: [0]\nenvs: [BabyAI-GoToObj-v0, BabyAI-OpenDoor-v0]\nmethods:\n"
        "  - {hints: none}\n  - {hints: oracle, envs: [BabyAI-OpenDoor-v0]}\n"
    )
    runs, _ = load_runs(config)
    assert [(a.env, a.hints) for a, _ in runs] == [
        ("BabyAI-GoToObj-v0", "none"),
        ("BabyAI-OpenDoor-v0", "none"),
        ("BabyAI-OpenDoor-v0", "oracle"),
    ]
    config.write_text("envs: [BabyAI-GoToObj-v0]\nmethods:\n  - {envs: [BabyAI-Other-v0]}\n")
    with pytest.raises(SweepConfigError, match="not in the grid"):
        load_runs(config)


@pytest.mark.parametrize(
    ("flags", "ray", "address"),
    [([], False, None), (["--ray"], True, None), (["--ray", "auto"], True, "auto")],
)
def test_the_cli_hands_the_ray_choice_to_the_sweep(
    monkeypatch: pytest.MonkeyPatch,
    tmp_path: Path,
    flags: list[str],
    ray: bool,
    address: str | None,
) -> None:
    import sys

    import rl_trainer.running.sweep
    from rl_trainer import cli

    monkeypatch.chdir(tmp_path)
    Path("grid.yaml").write_text("frames: 100\n")  # the CLI checks its runs first
    seen: dict[str, object] = {}

    def fake_sweep(path: Path, **kwargs: object) -> list[Path]:
        seen.update(kwargs, path=path)
        return []

    monkeypatch.setattr(rl_trainer.running.sweep, "sweep", fake_sweep)
    monkeypatch.setattr(sys, "argv", ["rl-trainer", "sweep", "grid.yaml", *flags])
    cli.main()
    assert seen == {"path": Path("grid.yaml"), "ray": ray, "ray_address": address}


def test_an_env_may_have_settings_of_its_own_and_a_method_overrides_them(tmp_path: Path) -> None:
    config = tmp_path / "grid.yaml"
    config.write_text(
        "seeds: [0]\nframes: 999\nenvs:\n  BabyAI-GoToObj-v0: {frames: 100}\n"
        "  BabyAI-OpenDoor-v0:\nmethods:\n  - {hints: none}\n  - {hints: oracle, frames: 7}\n"
    )
    runs, _ = load_runs(config)
    assert [(a.env, a.hints, a.frames) for a, _ in runs] == [
        ("BabyAI-GoToObj-v0", "none", 100),
        ("BabyAI-GoToObj-v0", "oracle", 7),
        ("BabyAI-OpenDoor-v0", "none", 999),
        ("BabyAI-OpenDoor-v0", "oracle", 7),
    ]
    config.write_text("envs:\n  BabyAI-GoToObj-v0: {frams: 100}\n")
    with pytest.raises(SweepConfigError, match="frams"):
        load_runs(config)


def test_a_finished_run_of_another_budget_is_not_done_and_is_not_resumed_over(
    tmp_path: Path,
) -> None:
    from rl_trainer.running.sweep import conflict

    args = TrainArgs(out=tmp_path, frames=100, resume=True)
    folder = run_dir_for(args, 0)
    folder.mkdir(parents=True)
    assert pending([(args, 0)]) == [(args, 0)]
    assert conflict(args, 0) is None  # nothing there to lose
    (folder / "summary.json").write_text(json.dumps({"frames": 200}))
    assert pending([(args, 0)]) == [(args, 0)]
    assert "is of 200 frames, not 100" in str(conflict(args, 0))
    (folder / "summary.json").write_text(json.dumps({"frames": 100}))
    assert pending([(args, 0)]) == []


@pytest.mark.parametrize("key", ["env", "seeds"])
def test_an_env_may_not_set_what_the_grid_sets(tmp_path: Path, key: str) -> None:
    config = tmp_path / "grid.yaml"
    config.write_text(f"envs:\n  BabyAI-GoToObj-v0: {{{key}: 1}}\n")
    with pytest.raises(SweepConfigError, match="belong to the grid"):
        load_runs(config)


def test_llm_methods_that_need_different_hint_servers_are_refused(tmp_path: Path) -> None:
    config = tmp_path / "grid.yaml"
    methods = "methods:\n  - {hints: llm}\n  - {hints: llm, %s}\n"
    config.write_text("seeds: [0]\nbackend: mock\n" + methods % "hint_every: 5")
    assert len(load_runs(config)[0]) == 2
    config.write_text("seeds: [0]\nbackend: mock\n" + methods % "adapter: models/a")
    with pytest.raises(SweepConfigError, match="different hint servers"):
        load_runs(config)
    config.write_text("seeds: [0]\nadapter: models/a\n" + methods % "hint_every: 5")
    assert {a.adapter for a, _ in load_runs(config)[0]} == {Path("models/a")}
