"""The results page: thesis figures beside ours, bootstrap intervals, robustness, pending."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import pytest

from rl_trainer.reporting.report import seed_sd
from rl_trainer.reporting.results_page import bootstrap_mean, results_page
from rl_trainer.running.runlog import FIELDS, Episode

ENV = "BabyAI-GoToObj-v0"


def fake_run(root: Path, method: str, seed: int, successes: list[bool], env: str = ENV) -> None:
    """A finished run's two files, as run_one writes them."""
    run = root / env / f"ppo-{method.replace(' ', '_').replace('=', '')}" / f"seed{seed}"
    run.mkdir(parents=True)
    rows = [Episode((i + 1) * 100, float(s), 10, s, None, None) for i, s in enumerate(successes)]
    lines = [",".join(FIELDS)] + [",".join(str(v) for v in asdict(r).values()) for r in rows]
    (run / "episodes.csv").write_text("\n".join(lines) + "\n")
    summary = {"env": env, "algo": "ppo", "method": method, "seed": seed, "frames": 200_000}
    (run / "summary.json").write_text(json.dumps(summary))


def test_the_bootstrap_interval_holds_the_mean_and_spans_the_seeds() -> None:
    mean, low, high = bootstrap_mean([0.2, 0.5, 0.8])
    assert mean == pytest.approx(0.5)
    assert 0.2 - 1e-9 <= low < mean < high <= 0.8 + 1e-9
    assert bootstrap_mean([0.4, 0.4, 0.4]) == pytest.approx((0.4, 0.4, 0.4))


def test_the_page_sets_ours_beside_the_thesis_and_judges_robustness(tmp_path: Path) -> None:
    runs = tmp_path / "results"
    for seed in range(3):
        fake_run(runs, "baseline", seed, [False] * 100 + [True] * 100)  # ends at 100%
        fake_run(runs, "oracle f=1", seed, [True] * 200)
        # q=1.0 ends at 70% over the last 100: 30 points below the baseline
        fake_run(runs, "noisy q=1.0", seed, [False] * 130 + [True] * 70)
    page = tmp_path / "docs" / "results.md"
    page.parent.mkdir()
    text = results_page(runs, page)

    assert page.read_text() == text
    baseline = next(line for line in text.splitlines() if line.startswith("| baseline |"))
    cells = [c.strip() for c in baseline.split("|")]
    assert cells[2:5] == ["200K", "3", "100.0 [100.0, 100.0]"]
    assert cells[6] == "100.0"  # the thesis's Table 5.4 GoToObj baseline
    assert "1.08M / 1.58M" in baseline  # and its Table 5.5 frames
    assert "q = 1.0 costs 30.0 points" in text
    assert "NOT met" in text
    assert (tmp_path / "docs" / "results" / f"{ENV}_curves.png").stat().st_size > 0
    assert (tmp_path / "docs" / "results" / "robustness.png").stat().st_size > 0


def test_thresholds_never_reached_by_some_seeds_are_counted(tmp_path: Path) -> None:
    runs = tmp_path / "results"
    fake_run(runs, "baseline", 0, [False] * 100 + [True] * 100)
    fake_run(runs, "baseline", 1, [False] * 200)
    text = results_page(runs, tmp_path / "results.md")
    assert "(1/2 never)" in text


def test_unfinished_runs_of_the_configs_are_listed_as_pending(tmp_path: Path) -> None:
    runs = tmp_path / "results"
    fake_run(runs, "baseline", 0, [True] * 120)
    config = tmp_path / "grid.yaml"
    config.write_text(
        f"out: {runs}\nframes: 200000\nseeds: [0, 1]\nenvs: [{ENV}]\n"
        "methods:\n  - {name: baseline, hints: none}\n"
    )
    text = results_page(runs, tmp_path / "results.md", [config])
    assert "1 of 2 runs finished" in text
    assert f"pending: {ENV} baseline, seeds [1]" in text


def test_the_extended_domains_get_a_section_each_with_their_own_table(tmp_path: Path) -> None:
    games = tmp_path / "tictactoe"
    for seed in range(2):
        run = games / "tictactoe_v3" / "dqn-baseline" / f"seed{seed}"
        run.mkdir(parents=True)
        returns = [1.0, 1.0, 0.0, -1.0]  # 50% won, 25% drawn, 25% lost
        rows = [Episode((i + 1) * 5, r, 5, r > 0, None, None) for i, r in enumerate(returns)]
        lines = [",".join(FIELDS)] + [",".join(str(v) for v in asdict(e).values()) for e in rows]
        (run / "episodes.csv").write_text("\n".join(lines) + "\n")
        summary = {
            "env": "tictactoe_v3",
            "domain": "tictactoe",
            "opponent": "random",
            "algo": "dqn",
            "method": "baseline",
            "seed": seed,
            "frames": 20,
        }
        (run / "summary.json").write_text(json.dumps(summary))
    fake_run(tmp_path / "minigrid", "baseline", 0, [True] * 120)
    text = results_page(tmp_path / "minigrid", tmp_path / "results.md", extended=[games])
    assert "## TicTacToe (thesis section 5.3.1)" in text
    row = next(line for line in text.splitlines() if "tictactoe_v3-vs-random" in line)
    assert "| 2 | 50.0 ± 0.0 | 25.0 ± 0.0 | 25.0 ± 0.0 |" in row
    assert "--extended" in text.splitlines()[2]
    assert (tmp_path / "results" / "tictactoe_v3-vs-random_curves.png").stat().st_size > 0


def test_seeds_of_different_budgets_are_marked_mixed(tmp_path: Path) -> None:
    runs = tmp_path / "results"
    fake_run(runs, "baseline", 0, [True] * 120)
    fake_run(runs, "baseline", 1, [True] * 120)
    summary = runs / ENV / "ppo-baseline" / "seed1" / "summary.json"
    summary.write_text(json.dumps(json.loads(summary.read_text()) | {"frames": 50_000}))
    text = results_page(runs, tmp_path / "results.md")
    assert "| baseline | 50K / 200K (mixed) | 2 |" in text


def test_hint_quality_is_the_share_of_shown_hints_that_were_the_bots(tmp_path: Path) -> None:
    runs = tmp_path / "results"
    for seed, matched in enumerate((0.4, 0.6)):
        fake_run(runs, "llm f=5", seed, [True] * 120)
        summary = runs / ENV / "ppo-llm_f5" / f"seed{seed}" / "summary.json"
        quality = {"shown": 100, "matched_oracle": matched, "best_constant": None}
        summary.write_text(json.dumps(json.loads(summary.read_text()) | {"hint_quality": quality}))
    fake_run(runs, "baseline", 0, [True] * 120)
    text = results_page(runs, tmp_path / "results.md")
    head = next(line for line in text.splitlines() if line.startswith("| method |"))
    column = [c.strip() for c in head.split("|")].index("hint = bot %")
    cells = {
        line.split("|")[1].strip(): [c.strip() for c in line.split("|")][column]
        for line in text.splitlines()
        if line.startswith(("| llm f=5 |", "| baseline |"))
    }
    assert cells == {"llm f=5": "50", "baseline": "–"}


def game_run(root: Path, method: str, seed: int, returns: list[float]) -> None:
    """A finished TicTacToe run against the random opponent with these game returns."""
    run = root / "tictactoe_v3" / f"dqn-{method.replace(' ', '_')}" / f"seed{seed}"
    run.mkdir(parents=True)
    rows = [Episode((i + 1) * 5, r, 5, r > 0, None, None) for i, r in enumerate(returns)]
    lines = [",".join(FIELDS)] + [",".join(str(v) for v in asdict(e).values()) for e in rows]
    (run / "episodes.csv").write_text("\n".join(lines) + "\n")
    summary = {
        "env": "tictactoe_v3",
        "domain": "tictactoe",
        "opponent": "random",
        "algo": "dqn",
        "method": method,
        "seed": seed,
        "frames": 5 * len(returns),
    }
    (run / "summary.json").write_text(json.dumps(summary))


def test_the_spread_over_seeds_is_the_sample_standard_deviation(tmp_path: Path) -> None:
    assert float(seed_sd([1.0, 2.0, 3.0])) == pytest.approx(1.0)  # ddof 0 would say 0.82
    assert float(seed_sd([4.0])) == 0.0
    games = tmp_path / "tictactoe"
    game_run(games, "baseline", 0, [1.0, 1.0, 0.0, -1.0])  # 50% won
    game_run(games, "baseline", 1, [1.0, 0.0, 0.0, -1.0])  # 25% won
    fake_run(tmp_path / "minigrid", "baseline", 0, [True] * 120)
    text = results_page(tmp_path / "minigrid", tmp_path / "results.md", extended=[games])
    row = next(line for line in text.splitlines() if "tictactoe_v3-vs-random" in line)
    assert "| 2 | 37.5 ± 17.7 |" in row  # ddof 0: ± 12.5


def test_methods_that_are_the_same_experiment_are_marked(tmp_path: Path) -> None:
    games = tmp_path / "tictactoe"
    for seed in range(2):
        same = [1.0, float(seed), -1.0]
        game_run(games, "oracle f=5", seed, same)
        game_run(games, "llm f=5 (mock)", seed, same)
        game_run(games, "oracle f=1", seed, [1.0, 1.0, float(seed)])
    fake_run(tmp_path / "minigrid", "baseline", 0, [True] * 120)
    text = results_page(tmp_path / "minigrid", tmp_path / "results.md", extended=[games])
    rows = {
        line.split("|")[3].strip()
        for line in text.splitlines()
        if line.startswith("| tictactoe_v3-vs-random")
    }
    assert rows == {"llm f=5 (mock) (= oracle f=5)", "oracle f=5 (= llm f=5 (mock))", "oracle f=1"}
    assert "is the same experiment as that one" in text


def deal_run(root: Path, method: str, seed: int, returns: list[float], algo: str = "ppo") -> None:
    """A finished DoND run against the value-aware partner with these episode returns."""
    run = root / "DoND-value-aware-v0" / f"{algo}-{method.replace(' ', '_')}" / f"seed{seed}"
    run.mkdir(parents=True)
    rows = [Episode((i + 1) * 3, r, 3, r > 0, None, None) for i, r in enumerate(returns)]
    lines = [",".join(FIELDS)] + [",".join(str(v) for v in asdict(e).values()) for e in rows]
    (run / "episodes.csv").write_text("\n".join(lines) + "\n")
    summary = {
        "env": "DoND-value-aware-v0",
        "domain": "dond",
        "algo": algo,
        "method": method,
        "seed": seed,
        "frames": 3 * len(returns),
    }
    (run / "summary.json").write_text(json.dumps(summary))


def test_dond_returns_are_judged_against_the_spread_and_set_beside_fixed_policies(
    tmp_path: Path,
) -> None:
    deals = tmp_path / "dond"
    for seed, (base, expert, near) in enumerate([(4.0, 8.0, 4.5), (5.0, 9.0, 5.0)]):
        deal_run(deals, "baseline", seed, [base] * 100)
        deal_run(deals, "expert f=1", seed, [expert] * 100)
        deal_run(deals, "random f=1", seed, [near] * 100)
    fake_run(tmp_path / "minigrid", "baseline", 0, [True] * 120)
    text = results_page(tmp_path / "minigrid", tmp_path / "results.md", extended=[deals])
    verdict = next(line for line in text.splitlines() if "the best hinted method" in line)
    assert "expert f=1, ends at 8.50 against the baseline's 4.50 (+4.00), beyond" in verdict
    references = [  # | env | fixed policy | return | success % |
        line
        for line in text.splitlines()
        if line.startswith("| DoND-value-aware-v0 |") and line.count("|") == 5
    ]
    policies = {line.split("|")[2].strip(): float(line.split("|")[3]) for line in references}
    assert set(policies) >= {"expert", "propose, then AGREE"}
    assert policies["propose, then AGREE"] < 0.65 * policies["expert"]


def test_a_gap_inside_the_seeds_spread_is_said_to_be_inside(tmp_path: Path) -> None:
    deals = tmp_path / "dond"
    for seed, (base, hinted) in enumerate([(4.0, 6.0), (7.0, 6.0)]):
        deal_run(deals, "baseline", seed, [base] * 100)
        deal_run(deals, "expert f=1", seed, [hinted] * 100)
    fake_run(tmp_path / "minigrid", "baseline", 0, [True] * 120)
    text = results_page(tmp_path / "minigrid", tmp_path / "results.md", extended=[deals])
    assert "(+0.50), inside the seeds' spread (2.12" in text


def test_each_algorithm_is_judged_against_its_own_baseline(tmp_path: Path) -> None:
    deals = tmp_path / "dond"
    for seed, (ppo, dqn) in enumerate([(4.0, 1.0), (5.0, 1.5)]):
        deal_run(deals, "baseline", seed, [ppo] * 100)
        deal_run(deals, "expert f=1", seed, [8.0 + seed] * 100)
        deal_run(deals, "baseline", seed, [dqn] * 100, algo="dqn")
        deal_run(deals, "expert f=1", seed, [2.0] * 100, algo="dqn")
    fake_run(tmp_path / "minigrid", "baseline", 0, [True] * 120)
    text = results_page(tmp_path / "minigrid", tmp_path / "results.md", extended=[deals])
    assert (
        "(ppo): the best hinted method, expert f=1, ends at 8.50 against the baseline's 4.50"
        in text
    )
    assert (
        "(dqn): the best hinted method, expert f=1, ends at 2.00 against the baseline's 1.25"
        in text
    )


def test_the_thesis_budget_runs_get_their_section_with_those_under_way(tmp_path: Path) -> None:
    budget = tmp_path / "thesis"
    fake_run(budget, "oracle f=1", 42, [True] * 1_200, env="BabyAI-PickupLoc-v0")
    fake_run(budget, "baseline", 42, [False] * 300, env="BabyAI-PickupLoc-v0")
    (budget / "BabyAI-PickupLoc-v0" / "ppo-baseline" / "seed42" / "summary.json").unlink()
    fake_run(tmp_path / "minigrid", "baseline", 0, [True] * 120)
    text = results_page(tmp_path / "minigrid", tmp_path / "results.md", thesis_budget=budget)
    section = text.split("## The thesis's settings at the thesis's budget", 1)[1]
    row = next(line for line in section.splitlines() if line.startswith("| oracle f=1 |"))
    assert "| 99.4 |" in row  # the thesis's own Table 5.4 figure beside ours
    assert "ppo-baseline/seed42`: 30,000 frames so far" in section
    assert "--thesis-budget" in text.splitlines()[2]


def test_the_student_runs_get_their_section_beside_the_grid_s_baseline(tmp_path: Path) -> None:
    student = tmp_path / "student"
    fake_run(student, "llm f=5 prior student", 0, [True] * 300)
    summary_path = student / ENV / "ppo-llm_f5_prior_student" / "seed0" / "summary.json"
    summary = json.loads(summary_path.read_text())
    summary["domain"] = "minigrid"
    summary["student"] = {
        "enabled": True,
        "students": [
            {"domain": "minigrid", "labels": 1_500, "agreement": 0.9, "recent_agreement": 1.0},
            {"domain": "minigrid", "labels": 500, "agreement": 0.5, "recent_agreement": 0.5},
        ],
    }
    summary["ledger"] = {"hints": 400, "answers": {"student": 300, "near": 60, "neutral": 40}}
    summary_path.write_text(json.dumps(summary))
    fake_run(tmp_path / "minigrid", "baseline", 0, [False] * 300)
    text = results_page(tmp_path / "minigrid", tmp_path / "results.md", student=student)
    section = text.split("## The embedded LLM through the student", 1)[1].split("\n## ", 1)[0]
    methods = [line.split("|")[1].strip() for line in section.splitlines() if "| 200K |" in line]
    assert methods == ["baseline", "llm f=5 prior student"]  # the grid's baseline beside it
    row = next(line for line in section.splitlines() if "| llm f=5 prior student | 1 |" in line)
    # the student's agreement weighted by its labels, and its share of the run's hints
    assert "| 80.0 |" in row
    assert row.rstrip().endswith("| 75.0 |")
    assert "--student" in text.splitlines()[2]
