"""What a results page compares with: the thesis's own figures, as data a domain supplies
(``TrainerDomain.thesis``, ``TrainerDomain.results_section``)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass


@dataclass(frozen=True)
class ThesisEnv:
    budget: int
    """Frames per run in the thesis (one seed, 42)."""
    final: dict[str, float]
    """Final rolling success % (Table 5.4, and 5.6 for +text), by our method label."""
    frames: dict[str, dict[str, str]]
    """Frames to thresholds (Table 5.5), as the thesis writes them."""
    figures: str
    """Its code's folder of this env's plots (under ``ThesisComparison.figures``)."""


@dataclass(frozen=True)
class ThesisComparison:
    """The page's main part: the thesis's figures for some of a domain's envs."""

    figures: str
    """Where the thesis's own plots are (PNG in its repository, linked rather than copied)."""
    envs: Mapping[str, ThesisEnv]
    """By env id."""
    robustness_envs: tuple[str, ...]
    """The envs of the robustness plot (noisy hints)."""
    differences: str
    """How these runs differ from the thesis's (markdown), unless the page gets an intro."""
