"""Backends and the one place that builds one from the settings."""

from __future__ import annotations

from hint_server.backends.base import Backend, BackendAnswer, BackendRequest
from hint_server.backends.mock import MockBackend
from hint_server.settings import BackendName, Settings


def build_backend(settings: Settings) -> Backend:
    if settings.backend is BackendName.mock:
        return MockBackend(
            latency_ms=settings.mock_latency_ms,
            failure_rate=settings.mock_failure_rate,
            malformed_rate=settings.mock_malformed_rate,
            seed=settings.mock_seed,
        )
    raise ValueError(f"unknown backend {settings.backend!r}")


__all__ = ["Backend", "BackendAnswer", "BackendRequest", "MockBackend", "build_backend"]
