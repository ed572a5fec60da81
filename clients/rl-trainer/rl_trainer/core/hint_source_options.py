"""The settings ``rl-trainer train`` and ``hint-eval`` share, declared once: how much history a
hint request carries and, where no ``--server`` is given, what the local hint server serves.

The two CLIs differ on purpose where their jobs do: ``hint-eval``'s deadline is a minute
(it measures quality, not speed) where a run's follows its warm-up, it asks one server where
a run may spread calls over several, and it writes under ``runs/hint-eval``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass
class HintSourceOptions:
    """What the hints are asked with, and from, when no server is named."""

    history: int = 4
    """p: the last p actions go into each hint request (the thesis's p)."""
    backend: str | None = None
    """The local server's backend (mock, transformers, ...; unset: its default, the
    embedded model)."""
    adapter: Path | None = None
    """The local server's LoRA adapter (``hint-tune train``'s folder, served merged); ask
    with the options it was trained for (--encoding, --prompting, --abstraction)."""
