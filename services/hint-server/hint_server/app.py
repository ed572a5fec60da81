"""The FastAPI application: wiring only (service, middleware, errors, routes, OpenAPI)."""

from __future__ import annotations

import gc
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi
from pydantic import TypeAdapter

from hint_server import __doc__ as DESCRIPTION
from hint_server.backends import Backend, build_backend
from hint_server.cache import HintCache, MemoryCache, RedisCache
from hint_server.errors import install_error_handlers
from hint_server.hint_log import HintLog
from hint_server.logs import configure_logging
from hint_server.metrics import Metrics
from hint_server.middleware import ApiKeyMiddleware, BodyLimitMiddleware, MetricsMiddleware
from hint_server.routes import router
from hint_server.service import HintService, ServiceConfig
from hint_server.settings import Settings
from hint_server.student import StudentConfig
from hint_server.ui import SHELL_PATHS as UI_SHELL_PATHS
from hint_server.ui import router as ui_router
from hintrl_schemas import HintBatchRequest, HintRequest

ROUTES = (
    "/v1/hints",
    "/v1/hint",
    "/v1/prompt",
    "/v1/student",
    "/healthz",
    "/readyz",
    "/metrics",
)


def build_cache(settings: Settings, metrics: Metrics) -> HintCache:
    if settings.cache_url:
        return RedisCache(
            settings.cache_url,
            timeout_s=settings.cache_timeout_s,
            retry_s=settings.cache_retry_s,
            metrics=metrics,
        )
    return MemoryCache(settings.cache_max_entries)


def build_hint_log(settings: Settings) -> HintLog | None:
    if settings.log_path is None:
        return None
    return HintLog(
        settings.log_path.expanduser(),
        max_bytes=settings.log_max_bytes,
        backups=settings.log_backups,
    )


def service_config(settings: Settings) -> ServiceConfig:
    return ServiceConfig(
        max_batch_size=settings.max_batch_size,
        max_wait_s=settings.max_wait_ms / 1000,
        max_concurrent_batches=settings.max_concurrent_batches,
        max_queue=settings.max_queue,
        max_queue_per_client=settings.max_queue_per_client,
        default_deadline_ms=settings.default_deadline_ms,
        ttl_s=settings.cache_ttl_s,
        ttl_jitter=settings.cache_ttl_jitter,
        prompt_sharing=settings.prompt_sharing,
        student=StudentConfig(
            min_confidence=settings.student_min_confidence,
            save_dir=settings.student_dir.expanduser() if settings.student_dir else None,
        )
        if settings.student
        else None,
        teacher_queue=settings.student_queue,
        teacher_rate_per_s=settings.student_teacher_rate,
        teacher_per_thousand=settings.student_teacher_share,
        min_confidence=settings.min_confidence,
    )


def create_app(
    settings: Settings | None = None,
    *,
    backend: Backend | None = None,
    cache: HintCache | None = None,
) -> FastAPI:
    """The app for ``settings``; tests may hand in their own backend or cache."""
    settings = settings or Settings()
    metrics = Metrics(max_client_labels=settings.max_client_labels)
    service = HintService(
        backend or build_backend(settings),
        cache or build_cache(settings, metrics),
        metrics,
        service_config(settings),
        hint_log=build_hint_log(settings),
    )

    @asynccontextmanager
    async def lifespan(_: FastAPI) -> AsyncIterator[None]:
        await service.start()
        try:
            yield
        finally:
            await service.stop(settings.drain_timeout_s)

    app = FastAPI(
        title="hintrl hint server", version="1", description=DESCRIPTION or "", lifespan=lifespan
    )
    app.state.settings = settings
    app.state.service = service
    app.state.metrics = metrics
    install_error_handlers(app)
    app.include_router(router)
    if settings.ui_enabled:
        app.include_router(ui_router)

    # Added innermost first: metrics see every answer, including 401 and 413.
    app.add_middleware(BodyLimitMiddleware, max_bytes=settings.max_body_bytes)
    if settings.api_key is not None:
        open_paths = {"/healthz", "/metrics"} if settings.metrics_public else {"/healthz"}
        if settings.ui_enabled:
            open_paths |= UI_SHELL_PATHS  # the lab's page and files only, never its data
        app.add_middleware(
            ApiKeyMiddleware, api_key=settings.api_key.get_secret_value(), open_paths=open_paths
        )
    app.add_middleware(MetricsMiddleware, metrics=metrics, routes=ROUTES)

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            schema = get_openapi(
                title=app.title, version=app.version, description=app.description, routes=app.routes
            )
            components = schema.setdefault("components", {}).setdefault("schemas", {})
            for name, adapter in (
                ("HintBatchRequest", TypeAdapter(HintBatchRequest)),
                ("HintRequest", TypeAdapter(HintRequest)),
            ):
                body = adapter.json_schema(ref_template="#/components/schemas/{model}")
                components.update(body.pop("$defs", {}))
                components[name] = body
            app.openapi_schema = schema
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
    return app


def freeze_startup_objects() -> None:
    """Keep the import-time objects (modules, schemas, routes) out of every full collection.

    Each full GC pass otherwise walks them all: with them frozen, p99 of a 64-hint cached
    batch through Redis fell from about 33 ms to 8 ms here.
    """
    gc.collect()
    gc.freeze()


def app_from_env() -> FastAPI:
    """Factory for uvicorn workers: each reads the same ``HINT_*`` settings.

    Each worker has its own in-process cache; set ``HINT_CACHE_URL`` to share one.
    """
    settings = Settings()
    configure_logging(settings.log_level, access_log=settings.access_log)
    app = create_app(settings)
    freeze_startup_objects()
    return app
