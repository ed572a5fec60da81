"""The prompt lab (``GET /ui``): a page and the two JSON/SVG routes only it needs.

The page itself is static (HTML, CSS, a little JavaScript from package data, nothing from a
CDN) and calls ``/ui/domains``, ``/ui/state.svg``, ``/v1/prompt`` and ``/v1/hint`` with the
key the user types in. The shell holds no data, so it is served without the API key (a
browser cannot send a bearer header when it opens a URL); every route that reads or
computes anything needs the key like the rest of the API.
"""

from __future__ import annotations

from importlib.resources import files
from typing import Any

import orjson
from fastapi import APIRouter, Request
from pydantic import TypeAdapter
from starlette.responses import Response

from hint_server.domains import SERVER_DOMAINS
from hint_server.errors import APIError
from hintrl_schemas import DOMAINS, DomainSpec, HintRequest

_STATIC = files("hint_server") / "static"
_PAGE = "index.html"
_MEDIA_TYPES = {
    _PAGE: "text/html; charset=utf-8",
    "lab.css": "text/css; charset=utf-8",
    "lab.js": "text/javascript; charset=utf-8",
}
# Read once: the files are a few kilobytes, and serving from memory needs no path handling.
_ASSETS = {name: (_STATIC / name).read_bytes() for name in _MEDIA_TYPES}

SHELL_PATHS = frozenset({"/ui", "/ui/", *(f"/ui/static/{n}" for n in _MEDIA_TYPES if n != _PAGE)})
"""The page's own files: static, no data, open without the key (see the module's doc).
``/ui/`` only redirects to ``/ui``."""

_request: TypeAdapter[HintRequest] = TypeAdapter(HintRequest)

router = APIRouter(prefix="/ui", include_in_schema=False)


def _asset(name: str) -> Response:
    # no-cache: an upgraded server's page is seen at once; the files are small.
    return Response(
        _ASSETS[name], media_type=_MEDIA_TYPES[name], headers={"Cache-Control": "no-cache"}
    )


@router.get("")
async def page() -> Response:
    return _asset(_PAGE)


@router.get("/static/{name}")
async def asset(name: str) -> Response:
    if name not in _ASSETS or name == _PAGE:
        raise APIError(404, f"no such file: {name}")
    return _asset(name)


def describe(spec: DomainSpec) -> dict[str, Any]:
    """What the page needs to build its form for one domain."""
    fields = spec.options_model.model_fields
    return {
        "name": spec.name,
        "actions": list(spec.actions),
        "example": spec.example,
        "options": [
            {
                "name": name,
                "choices": [_plain(c) for c in choices],
                "default": _plain(fields[name].default),
                "description": fields[name].description,
            }
            for name, choices in spec.option_choices().items()
        ],
        "picture": SERVER_DOMAINS[spec.name].draws_pictures(),
    }


def _plain(value: Any) -> Any:
    """An option's value as JSON writes it (an enumeration member as its value)."""
    return getattr(value, "value", value)


@router.get("/domains")
async def domains() -> Response:
    body = {"domains": [describe(spec) for spec in DOMAINS.values()]}
    return Response(orjson.dumps(body), media_type="application/json")


@router.post("/state.svg")
async def state_svg(request: Request) -> Response:
    """The request's state drawn by its domain; a bad request is the usual 422."""
    hint_request = _request.validate_json(await request.body())
    svg = SERVER_DOMAINS[hint_request.domain].picture(hint_request)
    if svg is None:
        raise APIError(404, f"no picture for domain {hint_request.domain} yet", param="domain")
    return Response(svg, media_type="image/svg+xml")
