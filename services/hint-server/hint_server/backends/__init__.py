"""Backends and the one place that builds one from the settings.

Each backend module imports its heavy dependencies only when it is built or started, so the
server with the mock backend never loads torch.
"""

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
    if settings.backend is BackendName.transformers:
        from hint_server.backends.transformers import TransformersBackend

        return TransformersBackend.from_settings(settings)
    if settings.backend is BackendName.openai:
        from hint_server.backends.openai import OpenAIBackend

        return OpenAIBackend.from_settings(settings)
    if settings.backend is BackendName.vllm:
        from hint_server.backends.vllm import VLLMBackend

        return VLLMBackend.from_settings(settings)
    raise ValueError(f"unknown backend {settings.backend!r}")


__all__ = ["Backend", "BackendAnswer", "BackendRequest", "MockBackend", "build_backend"]
