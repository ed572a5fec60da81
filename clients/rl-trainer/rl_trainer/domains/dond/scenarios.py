"""Deal-or-No-Deal scenarios (Lewis et al. 2017): the rules, a seeded sampler and a file format.

A scenario is the item counts and both agents' private values:

- three item types, each count 1 to 4, 5 to 7 items in all;
- each agent's values satisfy Σ count·value = 10;
- every item is worth something to at least one agent, and some item to both.

A scenario file holds one scenario per line, ``c0 v0 c1 v1 c2 v2`` for me and then for the
partner (twelve integers; the counts appear twice and must agree); blank lines and lines
starting with ``#`` are skipped.

>>> import numpy as np
>>> s = sample_scenario(np.random.default_rng(0))
>>> check_scenario(s) is None and parse_scenario(format_scenario(s)) == s
True
>>> parse_scenario("1 4 2 0 3 2  1 0 2 2 3 2")
Scenario(counts=(1, 2, 3), my_values=(4, 0, 2), partner_values=(0, 2, 2))
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hintrl_schemas.domains.dond import (
    MAX_COUNT,
    MAX_ITEMS,
    MIN_COUNT,
    MIN_ITEMS,
    TOTAL_VALUE,
    Allocation,
    worth,
)


@dataclass(frozen=True)
class Scenario:
    counts: Allocation
    my_values: Allocation
    partner_values: Allocation


def check_scenario(s: Scenario) -> None:
    """Raise ValueError saying which rule a scenario breaks."""
    if not all(MIN_COUNT <= c <= MAX_COUNT for c in s.counts):
        raise ValueError(f"each count must be {MIN_COUNT} to {MAX_COUNT}, got {s.counts}")
    if not MIN_ITEMS <= sum(s.counts) <= MAX_ITEMS:
        raise ValueError(f"{MIN_ITEMS} to {MAX_ITEMS} items in all, got {sum(s.counts)}")
    for who, values in (("my", s.my_values), ("partner", s.partner_values)):
        if min(values) < 0:
            raise ValueError(f"{who} values must not be negative, got {values}")
        if worth(values, s.counts) != TOTAL_VALUE:
            raise ValueError(f"{who} values {values} must total {TOTAL_VALUE} over {s.counts}")
    pairs = list(zip(s.my_values, s.partner_values, strict=True))
    if any(a == 0 and b == 0 for a, b in pairs):
        raise ValueError("every item must be worth something to at least one agent")
    if not any(a > 0 and b > 0 for a, b in pairs):
        raise ValueError("some item must be worth something to both agents")


@functools.cache
def value_vectors(counts: Allocation) -> tuple[Allocation, ...]:
    """Every value vector with Σ count·value = 10 for these counts."""
    return tuple(
        (a, b, c)
        for a in range(TOTAL_VALUE // counts[0] + 1)
        for b in range(TOTAL_VALUE // counts[1] + 1)
        for c in range(TOTAL_VALUE // counts[2] + 1)
        if worth((a, b, c), counts) == TOTAL_VALUE
    )


def sample_scenario(rng: np.random.Generator) -> Scenario:
    """Counts uniform among the allowed ones, each agent's values uniform among those that
    total 10, redrawn until the scenario keeps every rule."""
    while True:
        b, h, k = (int(x) for x in rng.integers(MIN_COUNT, MAX_COUNT + 1, size=3))
        counts = (b, h, k)
        if not MIN_ITEMS <= sum(counts) <= MAX_ITEMS:
            continue
        options = value_vectors(counts)
        mine = options[int(rng.integers(len(options)))]
        theirs = options[int(rng.integers(len(options)))]
        scenario = Scenario(counts, mine, theirs)
        try:
            check_scenario(scenario)
        except ValueError:
            continue
        return scenario


def format_scenario(s: Scenario) -> str:
    mine = " ".join(f"{c} {v}" for c, v in zip(s.counts, s.my_values, strict=True))
    theirs = " ".join(f"{c} {v}" for c, v in zip(s.counts, s.partner_values, strict=True))
    return f"{mine} {theirs}"


def parse_scenario(line: str) -> Scenario:
    """One line of a scenario file; ValueError when it is malformed or breaks a rule."""
    try:
        numbers = [int(x) for x in line.split()]
    except ValueError as error:
        raise ValueError(f"a scenario is twelve integers, got {line!r}") from error
    if len(numbers) != 12:
        raise ValueError(f"a scenario is twelve integers, got {len(numbers)}")
    mine, theirs = numbers[:6], numbers[6:]
    if mine[0::2] != theirs[0::2]:
        raise ValueError(f"both agents' counts must agree, got {mine[0::2]} and {theirs[0::2]}")
    c0, c1, c2 = mine[0::2]
    m0, m1, m2 = mine[1::2]
    t0, t1, t2 = theirs[1::2]
    scenario = Scenario((c0, c1, c2), (m0, m1, m2), (t0, t1, t2))
    check_scenario(scenario)
    return scenario


def read_scenarios(path: str | Path) -> list[Scenario]:
    """Every scenario of a file; ValueError naming the first bad line."""
    scenarios = []
    for number, line in enumerate(Path(path).read_text().splitlines(), start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        try:
            scenarios.append(parse_scenario(line))
        except ValueError as error:
            raise ValueError(f"{path}:{number}: {error}") from error
    if not scenarios:
        raise ValueError(f"{path}: no scenarios")
    return scenarios
