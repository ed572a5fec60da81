"""``hint-server``: every setting is a flag (``--port``) and a ``HINT_*`` variable."""

from __future__ import annotations

import os
from collections.abc import Sequence

import uvicorn
from fastapi import FastAPI
from pydantic import SecretStr

from hint_server.app import create_app, freeze_startup_objects
from hint_server.logs import configure_logging
from hint_server.settings import Settings


def parse_settings(argv: Sequence[str] | None = None) -> Settings:
    return Settings(_cli_parse_args=list(argv) if argv is not None else True)


def _export(settings: Settings) -> None:
    """Hand the flags to worker processes, which read their settings from the environment."""
    for name in settings.model_fields_set:
        value = getattr(settings, name)
        if isinstance(value, SecretStr):
            value = value.get_secret_value()
        os.environ[f"HINT_{name.upper()}"] = str(value.value if hasattr(value, "value") else value)


def main(argv: Sequence[str] | None = None) -> None:
    settings = parse_settings(argv)
    configure_logging(settings.log_level, access_log=settings.access_log)
    many = settings.workers > 1
    if many:
        _export(settings)
        app: str | FastAPI = "hint_server.app:app_from_env"
    else:
        app = create_app(settings)
        freeze_startup_objects()
    uvicorn.run(
        app,
        factory=many,
        workers=settings.workers,
        host=settings.host,
        port=settings.port,
        log_config=None,
        access_log=settings.access_log,
        timeout_graceful_shutdown=settings.drain_timeout_s,
    )


if __name__ == "__main__":
    main()
