"""What a run's summary says of the hint server's student (issue 28), for the report.

summary.json's ``student`` is the server's ``GET /v1/student`` at the run's end (None from
an older server or one that was gone). Its figures are the server's, over the server's life:
a sweep's runs share the server, so a later run's agreement includes the states earlier runs
labelled. The server keeps one student per domain and prompt options (and model); a run's
agreement is that of its domain's students, weighted by their labels (the trainer cannot
tell which of a domain's students was its own). The student's share of the answers is the
run's own: its ledger's ``student`` answers over the hints it asked.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

RECENT = 500
"""Labels in the server's ``recent_agreement``."""


def has_student(summary: Mapping[str, Any]) -> bool:
    """Whether the run's hint server had its student on."""
    status = summary.get("student")
    return isinstance(status, Mapping) and bool(status.get("enabled"))


def agreement(summary: Mapping[str, Any], *, recent: bool = False) -> float | None:
    """The share of the labels on which the run's domain's students predicted the model's
    answer before training on it (``recent``: over each one's last ``RECENT`` labels); None
    without a student or before its first label."""
    if not has_student(summary):
        return None
    key = "recent_agreement" if recent else "agreement"
    students = [s for s in summary["student"].get("students") or [] if isinstance(s, Mapping)]
    domain = summary.get("domain")
    mine = [s for s in students if s.get("domain") == domain] if domain else students
    weighed = []
    for s in mine:
        labels = int(s.get("labels") or 0)
        if s.get(key) is not None and labels > 0:
            weighed.append((float(s[key]), min(labels, RECENT) if recent else labels))
    total = sum(n for _, n in weighed)
    return sum(a * n for a, n in weighed) / total if total else None


def answer_share(summary: Mapping[str, Any]) -> float | None:
    """The share of the run's hints asked that the student answered (its ledger's)."""
    ledger = summary.get("ledger")
    if not has_student(summary) or not isinstance(ledger, Mapping) or not ledger.get("hints"):
        return None
    return float(ledger["answers"].get("student", 0)) / float(ledger["hints"])
