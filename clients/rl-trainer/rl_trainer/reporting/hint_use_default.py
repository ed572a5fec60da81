"""Issue 26's rule for the default ``--hint-use``, applied to runs on a held-out seed.

Issue 17 chose the prompt defaults on seeds the selection never saw; the hint-use default is
chosen the same way (``configs/hint_use_heldout.yaml``: seed 2, which the screen's seeds 0
and 1 did not include). The rule is stated here once, as code, so that the page states
what it computed and ``tests/test_defaults.py`` can hold ``TrainArgs().hint_use`` to the
line it records:

- a mode's gain on a source is its final success minus the baseline's on the same seed;
- a mode is eligible when it ran on every source and costs none of them ``ROBUSTNESS``
  points or more (the issue's robustness target: always-wrong hints cost < 10 points);
- the default is the eligible mode with the largest mean gain over the sources;
- where no mode but observation is eligible, observation (the thesis's method): a default
  must be safe for a source nobody has measured.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

ROBUSTNESS = 10.0
"""Points of final success a mode may not lose on any source (the issue's target: < 10)."""
FALLBACK = "observation"
"""The default where no other mode is eligible: the thesis's method."""
RECORD = "<!-- default-hint-use: {mode} -->"
"""The line the page records the choice in (``tests/test_defaults.py`` reads it)."""

Gains = Mapping[str, Mapping[str, float | None]]
"""Per source, per mode: the gain in points over the baseline, None where not measured."""


@dataclass(frozen=True)
class Choice:
    mode: str
    mean_gain: dict[str, float]
    """Per mode, its mean gain in points over the sources it ran on."""
    excluded: dict[str, str]
    """Per mode that is not eligible, why."""

    @property
    def fell_back(self) -> bool:
        """The choice is the fallback because no other mode was eligible."""
        return self.mode == FALLBACK and FALLBACK in self.excluded

    @property
    def record(self) -> str:
        return RECORD.format(mode=self.mode)


def choose(gains: Gains, modes: Sequence[str]) -> Choice:
    """Issue 26's rule over ``gains`` (source → mode → points), for ``modes`` in order of
    preference on a tie (the fallback first)."""
    mean_gain: dict[str, float] = {}
    excluded: dict[str, str] = {}
    for mode in modes:
        known = {s: float(v) for s, g in gains.items() if (v := g.get(mode)) is not None}
        if known:
            mean_gain[mode] = float(np.mean(list(known.values())))
        unmeasured = [s for s in gains if s not in known]
        costly = [s for s, v in known.items() if -v >= ROBUSTNESS - 1e-9]  # float noise
        if costly:
            worst = min(known[s] for s in costly)
            excluded[mode] = (
                f"costs {', '.join(costly)} {ROBUSTNESS:.0f} points or more ({-worst:.1f})"
            )
        elif unmeasured or not gains:
            excluded[mode] = f"not measured on {', '.join(unmeasured) or 'any source'}"
    eligible = [m for m in modes if m not in excluded]
    best = max(eligible, key=lambda m: mean_gain[m], default=FALLBACK)  # first on a tie
    return Choice(best, mean_gain, excluded)
