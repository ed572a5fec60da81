"""How good were the hints a run showed? Each shown hint against the oracle's action.

The oracle runs in the envs for this count only (``info["oracle_action"]``); the agent never
sees it. Beside the share of shown hints that matched the oracle stands the share that the
best constant would have matched over the same steps: always the oracle's most common
action there. Hints that do not beat it are no better than hinting, say, ``forward``
every time.

When the hint source does not need the oracle itself (LLM and random hints), the envs run
it in a sample of the episodes only (``SAMPLE`` by default, ``--hint-quality-sample``),
drawn at each reset: the BabyAI bot must follow a whole episode, so the sample is of
episodes. The count is then of the hints shown in those episodes: an unbiased estimate of
the same shares, with the bot planning in a tenth of the steps.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

SAMPLE = 0.1
"""The share of episodes whose hints are compared by default when only the count needs the
oracle: the BabyAI bot at every step cost about a fifth of an LLM-hinted run's frames/s
(mock server, f=5: 0.635 of unhinted throughput against 0.825 without the count)."""


@dataclass
class HintQuality:
    pairs: Counter[tuple[int, int]] = field(default_factory=Counter)
    """(shown hint, oracle action) → steps; each hint counted once, at the step it was
    asked for, and only where the oracle had an action."""

    def add(self, hint: int, oracle: int) -> None:
        self.pairs[hint, oracle] += 1

    def summary(self, actions: Sequence[str]) -> dict[str, Any] | None:
        """``{"shown", "matched_oracle", "best_constant": {"action", "share"}}``; None when
        no hint was compared."""
        shown = sum(self.pairs.values())
        if not shown:
            return None
        matched = sum(n for (hint, oracle), n in self.pairs.items() if hint == oracle)
        by_oracle: Counter[int] = Counter()
        for (_, oracle), n in self.pairs.items():
            by_oracle[oracle] += n
        # Ties go to the lowest index, so that the figure does not depend on arrival order.
        best = min(by_oracle, key=lambda a: (-by_oracle[a], a))
        return {
            "shown": shown,
            "matched_oracle": round(matched / shown, 4),
            "best_constant": {"action": actions[best], "share": round(by_oracle[best] / shown, 4)},
        }


def describe(quality: dict[str, Any]) -> str:
    """The summary as the user reads it after a run.

    >>> print(describe({"shown": 200, "matched_oracle": 0.62,
    ...                 "best_constant": {"action": "forward", "share": 0.571}}))
    hint quality: of 200 hints shown, 62.0% matched the oracle; always 'forward' (the oracle's most common action on those steps) would have matched 57.1%: the hints beat it by 4.9 points.
    """  # noqa: E501 - one printed line
    matched, best = quality["matched_oracle"], quality["best_constant"]
    margin = 100 * (matched - best["share"])
    verdict = (
        f"the hints beat it by {margin:.1f} points"
        if margin > 0
        else "the hints did not beat that constant"
    )
    return (
        f"hint quality: of {quality['shown']} hints shown, {100 * matched:.1f}% matched the "
        f"oracle; always {best['action']!r} (the oracle's most common action on those steps) "
        f"would have matched {100 * best['share']:.1f}%: {verdict}."
    )
