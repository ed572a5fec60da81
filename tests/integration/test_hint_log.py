"""The hint log (HINT_LOG_PATH): every model answer with its request, bounded, no secrets."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from pydantic import SecretStr, TypeAdapter

from hint_server.hint_log import HintLog
from hint_server.settings import Settings
from hintrl_schemas import HintRequest
from tests.helpers import RecordingBackend, distinct_requests, minigrid_request

KEY = "s3cret-key-0123456789"
single = TypeAdapter(HintRequest)


def lines(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text().splitlines()]


async def test_each_model_answer_is_logged_once_with_its_request_and_no_secret(
    make_client: Any, tmp_path: Path
) -> None:
    path = tmp_path / "hints.jsonl"
    backend = RecordingBackend(answers={1: "no idea"})
    settings = Settings(api_key=SecretStr(KEY), log_path=path)
    headers = {"authorization": f"Bearer {KEY}", "x-client-id": "trainer-secret-7"}
    requests = [minigrid_request(goal="pick up the red ball"), minigrid_request()]
    async with make_client(settings, backend=backend) as client:
        first = await client.post("/v1/hints", json={"requests": requests}, headers=headers)
        again = await client.post("/v1/hints", json={"requests": requests}, headers=headers)
    assert first.status_code == again.status_code == 200
    logged = lines(path)
    # One line per model answer: the valid one is a cache hit the second time; the invalid
    # one was not cached, so it was asked again (and answered by the rule this time).
    assert [entry["answer"] for entry in logged] == ["forward", "no idea", "forward"]
    assert [entry["action"] for entry in logged] == ["forward", None, "forward"]
    assert logged[0]["request"]["goal"] == "pick up the red ball"
    single.validate_python(logged[0]["request"])  # the request is replayable as it is
    text = path.read_text()
    for secret in (KEY, "trainer-secret-7", "Bearer"):
        assert secret not in text


def test_the_log_rotates_and_stays_bounded(tmp_path: Path) -> None:
    path = tmp_path / "hints.jsonl"
    log = HintLog(path, max_bytes=4096, backups=2)
    request = single.validate_python(minigrid_request())
    for _ in range(100):
        log.write(
            request,
            model_id="m",
            template_version="t",
            answer="forward",
            action="forward",
            distribution={"forward": 1.0},
        )
    log.close()
    files = sorted(p.name for p in tmp_path.iterdir())
    assert files == ["hints.jsonl", "hints.jsonl.1", "hints.jsonl.2"]
    assert all((tmp_path / f).stat().st_size <= 4096 for f in files)


def test_distinct_requests_are_distinct_lines(tmp_path: Path) -> None:
    path = tmp_path / "hints.jsonl"
    log = HintLog(path, max_bytes=1 << 20, backups=1)
    for raw in distinct_requests(3):
        log.write(
            single.validate_python(raw),
            model_id="m",
            template_version="t",
            answer="left",
            action="left",
            distribution=None,
        )
    log.close()
    assert len({json.dumps(e["request"]) for e in lines(path)}) == 3
