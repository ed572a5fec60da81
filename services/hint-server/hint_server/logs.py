"""Structured (JSON) logs for the server and uvicorn, configured once at start-up."""

from __future__ import annotations

import logging.config

from pythonjsonlogger.core import RESERVED_ATTRS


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
            "handlers": {
                "stderr": {"class": "logging.StreamHandler", "formatter": "json"},
            },
            "root": {"handlers": ["stderr"], "level": level.upper()},
            "loggers": {
                "uvicorn": {"level": level.upper()},
                # Per-request access lines cost more than serving a cached hint: opt-in.
                "uvicorn.access": {"level": level.upper() if access_log else "WARNING"},
            },
        }
    )
