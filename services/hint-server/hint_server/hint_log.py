"""The hint log: every model answer with its request, as JSON lines (``HINT_LOG_PATH``).

It is the server's debugging record and a distillation set for ``hint-tune collect
--teacher log``. Each line is what the model was asked and what it answered: the validated
request (domain, state, goal, history, options), the model id and template version, the
raw answer, the action it became and the distribution. Nothing from the HTTP layer is
written (no headers, no API key, no client id), so the file carries no secret. The file is
bounded: past ``max_bytes`` it rotates, keeping ``backups`` older files.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping
from logging.handlers import RotatingFileHandler
from pathlib import Path

import orjson

from hintrl_schemas.base import HintRequestBase

LOG_VERSION = 1
"""Bump when a line's fields change meaning (``hint-tune`` reads them)."""


class HintLog:
    """An append-only, rotating JSON-lines file of model answers."""

    def __init__(self, path: Path, *, max_bytes: int, backups: int) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        # A handler, not a named logger: several apps in one process (tests) keep apart,
        # and the root logger's configuration never reaches this file.
        self._handler = RotatingFileHandler(
            path, maxBytes=max_bytes, backupCount=backups, encoding="utf-8", delay=True
        )
        self._handler.setFormatter(logging.Formatter("%(message)s"))
        self.path = path

    def write(
        self,
        request: HintRequestBase,
        *,
        model_id: str,
        template_version: str,
        answer: str,
        action: str | None,
        distribution: Mapping[str, float] | None,
    ) -> None:
        line = orjson.dumps(
            {
                "v": LOG_VERSION,
                "time": round(time.time(), 3),
                "model_id": model_id,
                "template_version": template_version,
                "request": request.model_dump(mode="json", exclude={"deadline_ms"}),
                "answer": answer,
                "action": action,
                "distribution": dict(distribution) if distribution is not None else None,
            }
        ).decode()
        self._handler.handle(logging.makeLogRecord({"msg": line, "levelno": logging.INFO}))

    def close(self) -> None:
        self._handler.close()
