"""The running server fuzzed through its own OpenAPI spec (schemathesis): never a 5xx, and
every 4xx in the error envelope."""

from __future__ import annotations

import itertools
from collections import Counter
from collections.abc import Iterator
from typing import Any

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from schemathesis import GenerationMode
from schemathesis.core.result import Ok

from tests.processes import ServerProcess

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def server() -> Iterator[ServerProcess]:
    process = ServerProcess("--backend", "mock", "--max-body-bytes", "65536")
    yield process
    process.stop()


def assert_envelope_or_success(response: Any, curl: str) -> None:
    assert response.status_code < 500, (curl, response.text)
    if response.status_code >= 400:
        body = response.json()
        assert set(body) == {"error"}, response.text
        assert set(body["error"]) == {"type", "message", "param"}
        assert isinstance(body["error"]["message"], str)
        assert body["error"]["message"]


def test_no_5xx_and_every_4xx_in_the_envelope(server: ServerProcess) -> None:
    schema = schemathesis.openapi.from_url(f"{server.url}/openapi.json")
    operations = []
    for result in schema.get_all_operations():
        assert isinstance(result, Ok), result
        operations.append(result.ok())
    assert {op.path for op in operations} >= {"/v1/hints", "/v1/hint", "/v1/prompt"}
    statuses: Counter[int] = Counter()
    for operation, mode in itertools.product(operations, GenerationMode):
        if mode is GenerationMode.NEGATIVE and operation.method.upper() == "GET":
            continue  # no input to get wrong

        @given(case=operation.as_strategy(generation_mode=mode))
        @settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
        def call(case: Any) -> None:
            response = case.call(base_url=server.url, timeout=10)
            statuses[response.status_code] += 1
            assert_envelope_or_success(response, case.as_curl_command())

        call()
    print(dict(statuses))
    assert statuses[200] > 0
    assert sum(n for status, n in statuses.items() if 400 <= status < 500) > 0
