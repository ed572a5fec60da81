"""One error envelope for every failure: ``{"error": {"type", "message", "param"}}``."""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from typing import Any

import orjson
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from pydantic import ValidationError
from starlette.exceptions import HTTPException
from starlette.responses import Response

from hint_server.service import Overloaded
from hintrl_schemas import DOMAINS

log = logging.getLogger(__name__)

_TYPE_BY_STATUS = {
    400: "bad_request",
    401: "unauthorized",
    404: "not_found",
    405: "method_not_allowed",
    413: "too_large",
    415: "unsupported_media_type",
    422: "invalid_request",
    503: "overloaded",
}
_MAX_LISTED = 5


class APIError(Exception):
    def __init__(
        self,
        status: int,
        message: str,
        *,
        type: str | None = None,
        param: str | None = None,
        headers: Mapping[str, str] | None = None,
    ) -> None:
        super().__init__(message)
        self.status = status
        self.type = type or _TYPE_BY_STATUS.get(status, "error")
        self.message = message
        self.param = param
        self.headers = dict(headers or {})

    def response(self) -> Response:
        body = {"error": {"type": self.type, "message": self.message, "param": self.param}}
        return Response(
            orjson.dumps(body),
            status_code=self.status,
            media_type="application/json",
            headers=self.headers,
        )


def field_path(loc: Sequence[int | str]) -> str:
    """``("requests", 0, "minigrid", "state", "image", 3)`` -> ``requests[0].state.image[3]``.

    The domain name that pydantic puts in a location (the discriminated union's tag) is left
    out: it names the model, not a field the caller wrote.
    """
    path = ""
    previous: int | str | None = None
    for i, part in enumerate(loc):
        if isinstance(part, int):
            path += f"[{part}]"
        elif part in DOMAINS and (i == 0 or isinstance(previous, int)):
            pass
        else:
            path += f".{part}" if path else str(part)
        previous = part
    return path


def validation_error(
    errors: Sequence[Mapping[str, Any]], prefix: Sequence[str | int] = ()
) -> APIError:
    described = []
    for error in errors:
        loc = [p for p in (*prefix, *error["loc"]) if p != "body"]
        if error["type"] in ("union_tag_invalid", "union_tag_not_found"):
            loc.append("domain")
        path = field_path(loc)
        described.append((path or None, f"{path}: {error['msg']}" if path else error["msg"]))
    first_param = described[0][0] if described else None
    messages = [m for _, m in described[:_MAX_LISTED]]
    more = len(described) - len(messages)
    message = "; ".join(messages) + (f"; and {more} more" if more > 0 else "")
    if len(described) > 1:
        message = f"{len(described)} invalid fields: {message}"
    return APIError(422, message, param=first_param)


def install_error_handlers(app: FastAPI) -> None:
    async def on_api_error(_: Request, exc: Exception) -> Response:
        assert isinstance(exc, APIError)
        return exc.response()

    async def on_request_validation(_: Request, exc: Exception) -> Response:
        assert isinstance(exc, RequestValidationError)
        error = validation_error(list(exc.errors()))
        return error.response()

    async def on_validation(_: Request, exc: Exception) -> Response:
        assert isinstance(exc, ValidationError)
        error = validation_error(exc.errors(include_url=False, include_input=False))
        return error.response()

    async def on_overloaded(_: Request, exc: Exception) -> Response:
        assert isinstance(exc, Overloaded)
        retry_after = str(max(1, round(exc.retry_after_s)))
        return APIError(503, str(exc), headers={"Retry-After": retry_after}).response()

    async def on_http(_: Request, exc: Exception) -> Response:
        assert isinstance(exc, HTTPException)
        return APIError(exc.status_code, str(exc.detail), headers=exc.headers).response()

    async def on_unexpected(_: Request, exc: Exception) -> Response:
        log.exception("unhandled error", exc_info=exc)
        return APIError(500, "internal server error", type="internal_error").response()

    app.add_exception_handler(APIError, on_api_error)
    app.add_exception_handler(RequestValidationError, on_request_validation)
    app.add_exception_handler(ValidationError, on_validation)
    app.add_exception_handler(Overloaded, on_overloaded)
    app.add_exception_handler(HTTPException, on_http)
    app.add_exception_handler(Exception, on_unexpected)
