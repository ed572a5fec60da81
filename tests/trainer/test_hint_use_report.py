"""The hint-use page's held-out choice of the default and its full grid (issue 26)."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

import pytest

from rl_trainer.reporting.hint_use_default import choose
from rl_trainer.reporting.hint_use_report import BEGIN, END, write
from rl_trainer.running.runlog import FIELDS, Episode

PICKUP, GOTO, OPEN = "BabyAI-PickupLoc-v0", "BabyAI-GoToObj-v0", "BabyAI-OpenDoor-v0"
MODES = ["observation", "prior", "kickstart"]


def fake_run(
    root: Path,
    env: str,
    method: str,
    seed: int,
    successes: list[bool],
    *,
    hint_use: str | None = None,
    withheld: float | None = None,
    settings: dict[str, Any] | None = None,
) -> None:
    """A finished run's two files, as run_one writes them: 100 frames an episode; a hinted
    run (``hint_use`` given) shows a hint at every step."""
    slug = method.replace(" ", "_").replace("=", "").replace("+", "")
    run = root / env / f"ppo-{slug}" / f"seed{seed}"
    run.mkdir(parents=True)
    hinted = None if hint_use is None else 1.0
    rows = [
        Episode((i + 1) * 100, float(s), 10, s, hinted, hinted) for i, s in enumerate(successes)
    ]
    lines = [",".join(FIELDS)] + [",".join(str(v) for v in asdict(r).values()) for r in rows]
    (run / "episodes.csv").write_text("\n".join(lines) + "\n")
    summary: dict[str, Any] = {
        "env": env,
        "algo": "ppo",
        "method": method,
        "seed": seed,
        "frames": len(successes) * 100,
    }
    if hint_use is not None:
        summary["hint_use"] = hint_use
    if withheld is not None:
        summary["withheld"] = {"final_success": withheld}
    if settings is not None:
        summary["config"] = settings
    (run / "summary.json").write_text(json.dumps(summary))


def ending_at(percent: int, episodes: int = 200) -> list[bool]:
    """Episodes whose last 100 (the final success's window) succeed ``percent`` times."""
    return [False] * (episodes - 100) + [True] * percent + [False] * (100 - percent)


def heldout_runs(root: Path, final: dict[tuple[str, str], int]) -> None:
    """Seed 2's runs: ``final`` maps (env, method) to its final success %."""
    for (env, method), percent in final.items():
        mode = None if method == "baseline" else method.rsplit(" ", 1)[1]
        fake_run(root, env, method, 2, ending_at(percent), hint_use=mode)


def page(tmp_path: Path, **dirs: Path) -> tuple[str, str]:
    """The page written from a one-run screen and ``dirs``: (the doc, its results section)."""
    screen = tmp_path / "screen"
    fake_run(screen, PICKUP, "baseline", 0, ending_at(20))
    doc = tmp_path / "docs" / "hint-use.md"
    doc.parent.mkdir(exist_ok=True)
    doc.write_text(f"# Hint use\n\nprose before\n\n{BEGIN}\nold\n{END}\n\nprose after\n")
    write(screen, tmp_path / "no-reference", doc, **dirs)
    text = doc.read_text()
    return text, text.split(BEGIN, 1)[1].split(END, 1)[0]


# The rule, on its own -------------------------------------------------------------------


def test_the_largest_mean_gain_wins_among_the_modes_that_cost_no_source_10_points() -> None:
    gains = {
        "PickupLoc oracle f=1": {"observation": 0.0, "prior": 80.0, "kickstart": 20.0},
        "GoToObj noisy q=1.0": {"observation": 0.0, "prior": -15.0, "kickstart": -5.0},
        "GoToObj random": {"observation": 1.0, "prior": 0.0, "kickstart": -2.0},
    }
    choice = choose(gains, MODES)
    assert choice.mode == "kickstart"  # prior's mean (+21.7) is larger, but it costs 15
    assert choice.mean_gain["prior"] == pytest.approx(65.0 / 3)
    assert "prior" in choice.excluded
    assert "GoToObj noisy q=1.0" in choice.excluded["prior"]
    assert not choice.fell_back
    assert choice.record == "<!-- default-hint-use: kickstart -->"


def test_a_cost_of_exactly_10_points_misses_the_robustness_target() -> None:
    def with_cost(cost: float) -> str:
        gains = {
            "PickupLoc oracle f=1": {"observation": 0.0, "prior": 80.0},
            "GoToObj noisy q=1.0": {"observation": 0.0, "prior": -cost},
        }
        return choose(gains, MODES[:2]).mode

    assert with_cost(10.0) == "observation"  # the target: < 10 points
    assert with_cost((1.0 - 0.9) * 100) == "observation"  # 10 points as floats land: 9.99…
    assert with_cost(9.9) == "prior"


def test_a_mode_not_run_on_every_source_is_not_eligible() -> None:
    gains: dict[str, dict[str, float | None]] = {
        "PickupLoc oracle f=1": {"observation": 0.0, "prior": 80.0},
        "GoToObj random": {"observation": 0.0, "prior": None},
    }
    choice = choose(gains, MODES[:2])
    assert choice.mode == "observation"
    assert choice.excluded["prior"] == "not measured on GoToObj random"


def test_observation_is_the_fallback_when_no_mode_is_eligible() -> None:
    gains = {
        "PickupLoc oracle f=1": {"observation": 5.0, "prior": 80.0, "kickstart": 20.0},
        "GoToObj noisy q=1.0": {"observation": -12.0, "prior": -15.0, "kickstart": -11.0},
    }
    choice = choose(gains, MODES)
    assert choice.mode == "observation"
    assert choice.fell_back
    assert set(choice.excluded) == set(MODES)


def test_on_a_tie_the_mode_listed_first_wins() -> None:
    gains = {"PickupLoc oracle f=1": {"observation": 4.0, "prior": 4.0}}
    assert choose(gains, MODES[:2]).mode == "observation"


# The held-out section --------------------------------------------------------------------

HELD_OUT = {
    (PICKUP, "baseline"): 20,
    (PICKUP, "oracle f=1 observation"): 20,
    (PICKUP, "oracle f=1 prior"): 100,
    (PICKUP, "oracle f=1 kickstart"): 40,
    (GOTO, "baseline"): 100,
    (GOTO, "noisy q=1.0 observation"): 100,
    (GOTO, "noisy q=1.0 prior"): 85,
    (GOTO, "noisy q=1.0 kickstart"): 95,
    (GOTO, "random observation"): 100,
    (GOTO, "random prior"): 100,
    (GOTO, "random kickstart"): 98,
}


def test_the_section_tabulates_the_gains_and_records_the_rule_s_choice(tmp_path: Path) -> None:
    heldout_runs(tmp_path / "heldout", HELD_OUT)
    text, section = page(tmp_path, heldout_dir=tmp_path / "heldout")

    assert "### Choosing the default on a held-out seed" in section
    assert "Seed 2," in section
    pickup = next(line for line in section.splitlines() if line.startswith("| PickupLoc"))
    assert [c.strip() for c in pickup.split("|")[1:-1]] == [
        "PickupLoc oracle f=1",
        "20.0",
        "20.0 (+0.0)",
        "100.0 (+80.0)",
        "40.0 (+20.0)",
    ]
    noisy = next(line for line in section.splitlines() if line.startswith("| GoToObj noisy"))
    assert "85.0 (−15.0)" in noisy
    # kickstart: (20 − 5 − 2) / 3; prior's +21.7 is out for what it costs the wrong hints
    mean = next(line for line in section.splitlines() if line.startswith("| mean gain"))
    assert [c.strip() for c in mean.split("|")[1:-1]] == ["mean gain", "", "+0.0", "+21.7", "+4.3"]
    assert "- prior: mean gain +21.7 points; not eligible: costs GoToObj noisy q=1.0" in section
    assert "**The default: `kickstart`**" in section
    assert "Provisional" not in section
    # recorded once, inside the generated section, where the defaults test reads it
    assert text.count("<!-- default-hint-use:") == 1
    assert "<!-- default-hint-use: kickstart -->" in section
    assert "prose before" in text
    assert "prose after" in text
    assert "old" not in section


def test_with_every_other_mode_too_costly_the_record_is_observation(tmp_path: Path) -> None:
    heldout_runs(tmp_path / "heldout", HELD_OUT | {(GOTO, "noisy q=1.0 kickstart"): 90})
    _, section = page(tmp_path, heldout_dir=tmp_path / "heldout")
    assert "<!-- default-hint-use: observation -->" in section
    assert "no mode other than observation is eligible" in section


def goto_config(path: Path, runs: Path, methods: list[str]) -> Path:
    """A held-out config of GoToObj's baseline and ``methods`` ("random prior", ...)."""
    lines = "".join(
        f"  - {{name: {m}, hints: {m.split()[0]}, hint_use: {m.rsplit(' ', 1)[1]}}}\n"
        for m in methods
    )
    path.write_text(
        # the prior as the screen's runs were made, its head start kept
        f"out: {runs}\nprior_decay: 0\nseeds: [2]\nenvs:\n  {GOTO}: {{frames: 20_000}}\n"
        f"methods:\n  - {{name: baseline, hints: none}}\n{lines}"
    )
    return path


def test_unfinished_runs_of_the_config_are_named_and_keep_their_mode_out(tmp_path: Path) -> None:
    runs = tmp_path / "heldout"
    heldout_runs(runs, {k: v for k, v in HELD_OUT.items() if k[1] != "random kickstart"})
    # random prior is under way: 50 episodes logged, no summary yet
    (runs / GOTO / "ppo-random_prior" / "seed2" / "summary.json").unlink()
    rows = (runs / GOTO / "ppo-random_prior" / "seed2" / "episodes.csv").read_text().splitlines()
    (runs / GOTO / "ppo-random_prior" / "seed2" / "episodes.csv").write_text(
        "\n".join(rows[:51]) + "\n"
    )
    config = goto_config(tmp_path / "heldout.yaml", runs, ["random prior", "random kickstart"])
    _, section = page(tmp_path, heldout_dir=runs, heldout_config=config)

    assert (
        f"Not finished yet (2 runs of `{config}`): "
        "GoToObj random, prior, seed 2 (under way: 5,000 frames); "
        "GoToObj random, kickstart, seed 2." in section
    )
    random = next(line for line in section.splitlines() if line.startswith("| GoToObj random"))
    assert [c.strip() for c in random.split("|")[1:-1]][-2:] == ["not run", "not run"]
    assert "- kickstart: mean gain +7.5 points; not eligible: not measured on GoToObj random" in (
        section
    )
    assert "<!-- default-hint-use: observation -->" in section  # kickstart (+7.5 on two) waits
    assert "Provisional" in section


def test_a_config_whose_runs_have_all_finished_says_so(tmp_path: Path) -> None:
    runs = tmp_path / "heldout"
    heldout_runs(runs, HELD_OUT)
    config = goto_config(tmp_path / "heldout.yaml", runs, ["random prior", "random kickstart"])
    _, section = page(tmp_path, heldout_dir=runs, heldout_config=config)
    assert f"Every run of `{config}` has finished." in section
    assert "Provisional" not in section
    assert "<!-- default-hint-use: kickstart -->" in section


def test_the_prior_s_decay_runs_join_the_screen_s_rows_under_their_own_mode(
    tmp_path: Path,
) -> None:
    screen, decay = tmp_path / "screen", tmp_path / "decay"
    fake_run(screen, GOTO, "baseline", 0, ending_at(100))
    fake_run(screen, GOTO, "noisy q=1.0 prior", 0, ending_at(80), hint_use="prior")
    fake_run(
        decay,
        GOTO,
        "noisy q=1.0 prior d=0.1",
        0,
        ending_at(95),
        hint_use="prior",
        settings={"prior_decay": 0.1, "prior_gate": "scalar"},
    )
    doc = tmp_path / "hint-use.md"
    write(screen, tmp_path / "no-reference", doc, decay_dir=decay)
    rows = [line for line in doc.read_text().splitlines() if line.startswith("| noisy q=1.0")]
    assert [[c.strip() for c in r.split("|")[1:4]] for r in rows] == [
        ["noisy q=1.0", "prior", "1"],
        ["noisy q=1.0", "prior (decay 0.1)", "1"],
    ]
    text = doc.read_text()
    assert "Always-wrong hints (noisy q=1.0) on GoToObj, prior: it costs 20.0 points" in text
    assert "on GoToObj, prior (decay 0.1): it costs 5.0 points against the baseline (met" in text


def test_absent_folders_leave_their_sections_out(tmp_path: Path) -> None:
    text, section = page(
        tmp_path, heldout_dir=tmp_path / "no-heldout", grid_dir=tmp_path / "no-grid"
    )
    assert "### PickupLoc" in section
    assert "held-out" not in section
    assert "full grid" not in section
    assert "default-hint-use" not in text


# The full grid -----------------------------------------------------------------------------


def grid_runs(root: Path) -> None:
    """Three seeds on PickupLoc: the baseline reaches 50% late, the oracle early."""
    late = [False] * 1000 + [True] * 100  # 50% after 1,050 episodes: 105,000 frames (0.095 of it)
    for seed in range(3):
        fake_run(root, PICKUP, "baseline", seed, late, withheld=0.10)
        fake_run(root, PICKUP, "oracle f=1 prior", seed, [True] * 1100, hint_use="prior")
        f5 = [True] * 1000 + [True] * (95 - seed) + [False] * (5 + seed)
        fake_run(root, PICKUP, "oracle f=5 prior", seed, f5, hint_use="prior", withheld=0.05)
        wrong = [False] * 1020 + [True] * 80  # 80% against the baseline's 100%
        fake_run(root, PICKUP, "noisy q=1.0 prior", seed, wrong, hint_use="prior")
        fake_run(root, PICKUP, "random prior", seed, late, hint_use="prior")
    fake_run(root, OPEN, "oracle f=5 prior", 0, [True] * 200, hint_use="prior")


def test_the_grid_has_a_table_curves_and_targets_per_env(tmp_path: Path) -> None:
    grid_runs(tmp_path / "grid")
    _, section = page(tmp_path, grid_dir=tmp_path / "grid")

    assert "### The full grid (prior)" in section
    assert "Seeds 0, 1, 2;" in section
    pickup = section.split("#### PickupLoc", 1)[1].split("####", 1)[0].splitlines()
    f5 = next(line for line in pickup if line.startswith("| oracle f=5 | prior"))
    assert [c.strip() for c in f5.split("|")[1:-1]][:4] == [
        "oracle f=5",
        "prior",
        "3",
        "94.0 ± 1.0",
    ]
    assert "5.0 ± 0.0 |" in f5  # greedy with the hints withheld
    assert (tmp_path / "docs" / "hint-use-grid-PickupLoc.png").stat().st_size > 0
    assert (tmp_path / "docs" / "hint-use-grid-OpenDoor.png").stat().st_size > 0

    targets = section.split("#### Targets on the full grid", 1)[1]
    assert (
        "- Oracle f=1 on PickupLoc, prior: 100% final success at 110,000 frames "
        "(met: ≥ 90% within 500,000; 3 seeds)." in targets
    )
    ratio = next(
        line for line in targets.splitlines() if "Oracle f=5 on PickupLoc, prior: 50%" in line
    )
    # Every seed had it by its first 100-episode window: a floor, not a figure.
    assert "50% by the first 100-episode window on 3 of 3 seeds, a floor" in ratio
    assert "3 seeds, the baseline's 3" in ratio
    assert (
        "- Always-wrong hints (noisy q=1.0) on PickupLoc, prior: it costs 20.0 points "
        "against the baseline (not met: < 10; 3 seeds, the baseline's 3)." in targets
    )
    assert "- Random hints on PickupLoc, prior: 100% against the baseline's 100% (met:" in targets
    assert (
        "- Oracle f=5 on PickupLoc, prior, with the hints withheld: 5% greedy success against "
        "the baseline's 10% greedy (not met: at least as good; 3 seeds, the baseline's 3)."
    ) in targets
    assert "- OpenDoor: no baseline has finished; its other targets wait." in targets
