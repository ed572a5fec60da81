"""Structured (JSON) logs for the server and uvicorn, configured once at start-up."""

from __future__ import annotations

import logging.config
from contextvars import ContextVar

from pythonjsonlogger.core import RESERVED_ATTRS

client_id_var: ContextVar[str | None] = ContextVar("client_id", default=None)
"""The calling client's id, set per request, so that every log line of it names the client."""


class ClientIdFilter(logging.Filter):
    """Adds ``client_id`` to records logged while a request is handled (unless given)."""

    def filter(self, record: logging.LogRecord) -> bool:
        client_id = client_id_var.get()
        if client_id is not None and not hasattr(record, "client_id"):
            record.client_id = client_id
        return True


def configure_logging(level: str, *, access_log: bool = False) -> None:
    logging.config.dictConfig(
        {
            "version": 1,
            "disable_existing_loggers": False,
            "formatters": {
                "json": {
                    "()": "pythonjsonlogger.json.JsonFormatter",
                    "fmt": "%(asctime)s %(levelname)s %(name)s %(message)s",
                    "rename_fields": {"asctime": "time", "levelname": "level", "name": "logger"},
                    # uvicorn's copy of each message with terminal colour codes in it.
                    "reserved_attrs": [*RESERVED_ATTRS, "color_message"],
                }
            },
            "filters": {"client_id": {"()": ClientIdFilter}},
            "handlers": {
                "stderr": {
                    "class": "logging.StreamHandler",
                    "formatter": "json",
                    "filters": ["client_id"],
                },
            },
            "root": {"handlers": ["stderr"], "level": level.upper()},
            "loggers": {
                "uvicorn": {"level": level.upper()},
                # Per-request access lines cost more than serving a cached hint: opt-in.
                "uvicorn.access": {"level": level.upper() if access_log else "WARNING"},
            },
        }
    )
