"""The confidence gate: the one rule by which a hint the hinter is unsure of is not shown.

Both hinters of the server pass through it: the student (``StudentConfig.min_confidence``,
before its answer becomes a hint) and every hint the service answers
(``ServiceConfig.min_confidence``, or a caller's own threshold, ``X-Min-Confidence``), from
the model, the cache or the student alike. A hint below the threshold is the neutral hint
with reason ``unsure``. The gate reads the answer as it was computed and cached, so the
cache keeps the proposal itself and another threshold reads the same entry again.
"""

from __future__ import annotations

from hintrl_schemas import Hint, UnavailableReason


def sure(confidence: float | None, min_confidence: float) -> bool:
    """Whether an answer of ``confidence`` (the probability of the chosen answer) passes a
    gate at ``min_confidence``. An answer without a confidence (a generative backend's that
    states none) cannot be shown to be sure: it passes only an open gate (0).

    >>> sure(0.7, 0.6), sure(0.5, 0.6), sure(None, 0.0), sure(None, 0.6)
    (True, False, True, False)
    """
    if min_confidence <= 0:
        return True
    return confidence is not None and confidence >= min_confidence


def gated(hint: Hint, min_confidence: float) -> Hint:
    """``hint`` as it is when it passes the gate (or is neutral already); else the neutral
    hint with reason ``unsure``, its latency kept."""
    if not hint.available or sure(hint.confidence, min_confidence):
        return hint
    return Hint.neutral(UnavailableReason.unsure, hint.latency_ms)
