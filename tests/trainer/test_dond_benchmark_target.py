"""The DoND benchmark's training target says "met" only beyond the seeds' spread."""

from __future__ import annotations

from benchmarks.dond import Run, training_target


def runs(method: str, finals: list[float]) -> list[Run]:
    return [
        Run(method, seed, [0.0] * 9 + [f], 1.0, 0.8, None, 1.0) for seed, f in enumerate(finals)
    ]


def test_two_seeds_are_not_judged() -> None:
    # The committed figures: 6.48 ± 0.15 against 6.25 ± 0.11, once written up as "met".
    target = training_target(
        runs("baseline", [6.17, 6.33]) + runs("expert (structured)", [6.37, 6.59]), 30_000
    )
    assert "not judged" in target
    assert "on 2 seeds" in target


def test_a_difference_inside_the_spread_is_not_met_and_one_beyond_it_is() -> None:
    base = runs("baseline", [6.0, 6.3, 6.5])
    inside = training_target(base + runs("expert (structured)", [6.1, 6.4, 6.6]), 30_000)
    assert "NOT met (inside the seeds' spread)" in inside
    beyond = training_target(base + runs("expert (structured)", [7.5, 7.6, 7.7]), 30_000)
    assert "— met:" in beyond
