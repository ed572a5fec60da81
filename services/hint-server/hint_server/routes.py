"""The HTTP routes: parse, call the service, serialise. Nothing else happens here.

The hint routes decode their bodies themselves, with the wire structs (``hintrl_schemas.wire``)
and pydantic behind them for errors; FastAPI's own parsing (``json.loads``, then pydantic)
would take about four times as long per cached hint.
"""

from __future__ import annotations

from typing import Annotated, Any

import msgspec
import orjson
from fastapi import APIRouter, Depends, Header, Request
from prometheus_client import CONTENT_TYPE_LATEST, generate_latest
from pydantic import TypeAdapter
from starlette.responses import Response

from hint_server.errors import APIError, validation_error
from hint_server.logs import client_id_var
from hint_server.metrics import Metrics
from hint_server.service import ANONYMOUS, HintService, InvalidRequest, RenderFailed
from hintrl_schemas import (
    DOMAINS,
    ErrorResponse,
    Hint,
    HintBatchRequest,
    HintBatchResponse,
    HintRequest,
    PromptResponse,
    StudentStatus,
)
from hintrl_schemas.cache_key import to_wire
from hintrl_schemas.domains import WireRequest
from hintrl_schemas.protocol import WireBatchRequest, request_examples
from hintrl_schemas.wire import WireRequestBase

KEY_HEADER = "X-Hint-Key-Id"
"""On every batch response: ``/readyz``'s ``key.id``, the cache key's parameters."""

_batch_request = TypeAdapter(HintBatchRequest)
_wire_batch = msgspec.json.Decoder(WireBatchRequest)
_wire_single = msgspec.json.Decoder(WireRequest)
_single_request: TypeAdapter[HintRequest] = TypeAdapter(HintRequest)
_batch_response = TypeAdapter(HintBatchResponse)
_hint = TypeAdapter(Hint)
_prompt_response = TypeAdapter(PromptResponse)

ERRORS: dict[int | str, dict[str, Any]] = {
    status: {"model": ErrorResponse, "description": text}
    for status, text in (
        (401, "Missing or wrong API key"),
        (413, "Body too large"),
        (422, "Invalid request; `param` names the field"),
        (500, "The server failed on this request (`render_error`: its prompt)"),
        (503, "Overloaded; retry after `Retry-After` seconds"),
    )
}


def json_body(schema_name: str, *, batch: bool) -> dict[str, Any]:
    """OpenAPI for a body the route parses itself (``create_app`` adds the schemas), with
    one named example per registered domain."""
    examples = {
        name: {
            "summary": f"a {name} state" + (" in a batch of one" if batch else ""),
            "value": {"requests": [example]} if batch else example,
        }
        for name, example in request_examples().items()
    }
    return {
        "requestBody": {
            "required": True,
            "content": {
                "application/json": {
                    "schema": {"$ref": f"#/components/schemas/{schema_name}"},
                    "examples": examples,
                }
            },
        }
    }


# Dependencies are async: FastAPI runs a plain ``def`` one in a thread, a hop per request.
async def get_service(request: Request) -> HintService:
    service: HintService = request.app.state.service
    return service


async def get_metrics(request: Request) -> Metrics:
    metrics: Metrics = request.app.state.metrics
    return metrics


async def get_client_id(
    x_client_id: Annotated[
        str | None,
        Header(
            description="Who is asking (e.g. a trainer's run name): its share of the queue, "
            "its metrics label and its log lines. Unset: anonymous.",
            max_length=64,
            pattern=r"^[A-Za-z0-9][A-Za-z0-9._:@/-]*$",
        ),
    ] = None,
) -> str:
    client_id = x_client_id or ANONYMOUS
    client_id_var.set(client_id)
    return client_id


async def get_min_confidence(
    x_min_confidence: Annotated[
        float | None,
        Header(
            description="The caller's confidence gate for these hints (0 to 1): a hint whose "
            "probability is below it is neutral, reason unsure. Unset: the server's "
            "--min-confidence. A header, not a request field: the gate never changes a "
            "state's answer or its cache key, only whether the caller is shown it.",
            ge=0,
            le=1,
        ),
    ] = None,
) -> float | None:
    return x_min_confidence


ServiceDep = Annotated[HintService, Depends(get_service)]
MetricsDep = Annotated[Metrics, Depends(get_metrics)]
ClientDep = Annotated[str, Depends(get_client_id)]
GateDep = Annotated[float | None, Depends(get_min_confidence)]


# msgspec gives up on nesting deeper than it recurses (a tagged union skips every field it
# reads before the tag); pydantic then writes the error.
_FAST_PATH_REFUSED = (msgspec.MsgspecError, RecursionError)


def decode_batch(body: bytes) -> list[WireRequestBase]:
    """The fast decoder first; pydantic writes the error (or accepts what it was stricter on)."""
    try:
        return list(_wire_batch.decode(body).requests)
    except _FAST_PATH_REFUSED:
        return [to_wire(r) for r in _batch_request.validate_json(body).requests]


def decode_single(body: bytes) -> WireRequestBase:
    try:
        return _wire_single.decode(body)
    except _FAST_PATH_REFUSED:
        return to_wire(_single_request.validate_json(body))


def _json(content: bytes, status: int = 200) -> Response:
    return Response(content, status_code=status, media_type="application/json")


router = APIRouter()


@router.post(
    "/v1/hints",
    response_model=HintBatchResponse,
    responses=ERRORS,
    openapi_extra=json_body("HintBatchRequest", batch=True),
    summary="Hints for a batch of states, answered in order",
)
async def create_hints(
    request: Request, service: ServiceDep, client: ClientDep, gate: GateDep
) -> Response:
    requests = decode_batch(await request.body())
    try:
        hints, usage = await service.hints_with_usage(requests, client, gate)
    except InvalidRequest as exc:
        raise validation_error(exc.error.errors(), prefix=("requests", exc.index)) from None
    body = HintBatchResponse.model_construct(hints=hints, usage=usage)
    response = _json(_batch_response.dump_json(body))
    # Names the cache key's parameters, so a client's near cache sees a new model at once.
    response.headers[KEY_HEADER] = service.key_params()["id"]
    return response


@router.post(
    "/v1/hint",
    response_model=Hint,
    responses=ERRORS,
    openapi_extra=json_body("HintRequest", batch=False),
    summary="A hint for one state",
)
async def create_hint(
    request: Request, service: ServiceDep, client: ClientDep, gate: GateDep
) -> Response:
    hint_request = decode_single(await request.body())
    try:
        (hint,) = await service.hints([hint_request], client, gate)
    except InvalidRequest as exc:
        raise validation_error(exc.error.errors()) from None
    return _json(_hint.dump_json(hint))


@router.post(
    "/v1/prompt",
    response_model=PromptResponse,
    responses=ERRORS,
    openapi_extra=json_body("HintRequest", batch=False),
    summary="The prompt a model would see for this request (no model call)",
)
async def render_prompt(request: Request, service: ServiceDep) -> Response:
    hint_request = _single_request.validate_json(await request.body())
    try:
        prompt, key = service.prompt_for(hint_request)
    except RenderFailed as exc:
        # The request is valid and the server failed on it: a 5xx, never the caller's 422.
        message = f"{exc}: a server bug, logged; its hints answer backend_error"
        raise APIError(500, message, type="render_error") from None
    body = PromptResponse(
        prompt=prompt.text,
        allowed_actions=list(DOMAINS[hint_request.domain].actions),
        allowed_answers=list(prompt.allowed_answers),
        prefix_chars=len(prompt.prefix),
        prompt_tokens=service.backend.count_tokens(prompt.text),
        template_version=prompt.template_version,
        model_id=service.backend.model_id,
        adapter=adapter_of(service),
        cache_key=key,
    )
    return _json(_prompt_response.dump_json(body))


@router.get("/healthz", summary="Liveness: the process answers (never waits on the model)")
async def healthz() -> dict[str, str]:
    return {"status": "ok"}


@router.get(
    "/readyz",
    summary="Readiness: backend loaded; cache ok or degraded",
    responses={503: {"model": ErrorResponse, "description": "Backend not ready"}},
)
async def readyz(service: ServiceDep) -> Response:
    readiness = await service.readiness()
    if not readiness.ready:
        return APIError(
            503, f"backend {readiness.backend}; cache {readiness.cache}", type="not_ready"
        ).response()
    status = "ready" if readiness.cache == "ok" else "degraded"
    return _json(
        orjson.dumps(
            {
                "status": status,
                "backend": readiness.backend,
                "cache": readiness.cache,
                "key": service.key_params(),
                "adapter": adapter_of(service),
            }
        )
    )


@router.get(
    "/v1/student",
    summary="The student hinters: labels, student = teacher, the teacher's queue",
    response_model=StudentStatus,
    responses=ERRORS,
)
async def student(service: ServiceDep) -> StudentStatus:
    return StudentStatus.model_validate(service.student_status())


def adapter_of(service: HintService) -> str | None:
    """The served LoRA adapter's id (``lora-<name>@<hash>``); None without one. Only the
    transformers backend loads adapters, so the others have no such attribute."""
    adapter = getattr(service.backend, "adapter_name", None)
    return adapter if isinstance(adapter, str) else None


@router.get("/metrics", summary="Prometheus metrics", response_class=Response)
async def metrics(metrics: MetricsDep) -> Response:
    return Response(generate_latest(metrics.registry), media_type=CONTENT_TYPE_LATEST)
