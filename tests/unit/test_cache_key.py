from __future__ import annotations

import json
import os
import subprocess
import sys

import msgspec
import pytest
from pydantic import TypeAdapter

from hintrl_schemas import HintRequest, cache_key
from hintrl_schemas.domains import WireRequest
from tests.helpers import minigrid_request

# Changing this value invalidates every cache in the field: only ever on purpose, with a new
# SCHEMA_VERSION or template version.
GOLDEN = "hintrl:v1:bd20453c18a6a6e61844e14b80098d8c"
CONTEXT = {"model_id": "mock-rules-v1", "template_version": "v1", "decoding": {}}

single = TypeAdapter(HintRequest)


def key_of(request: dict[str, object], **context: object) -> str:
    return cache_key(single.validate_python(request), **{**CONTEXT, **context})  # type: ignore[arg-type]


def test_golden_key() -> None:
    assert key_of(minigrid_request()) == GOLDEN


def test_the_key_is_the_same_in_a_fresh_process_with_another_hash_seed() -> None:
    code = (
        "from pydantic import TypeAdapter; from hintrl_schemas import HintRequest, cache_key;"
        "from tests.helpers import minigrid_request;"
        "r = TypeAdapter(HintRequest).validate_python(minigrid_request());"
        "print(cache_key(r, model_id='mock-rules-v1', template_version='v1', decoding={}))"
    )
    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == GOLDEN


def test_wire_and_model_give_the_same_key_whatever_the_white_space() -> None:
    for text in (
        json.dumps(minigrid_request()),
        json.dumps(minigrid_request(), indent=3),
        json.dumps(minigrid_request(), separators=(",", ":")),
    ):
        wire = msgspec.json.decode(text, type=WireRequest)
        assert cache_key(wire, **CONTEXT) == GOLDEN  # type: ignore[arg-type]


def test_the_deadline_is_not_part_of_the_key() -> None:
    assert key_of(minigrid_request(deadline_ms=3)) == key_of(minigrid_request(deadline_ms=900))


def test_everything_that_changes_an_answer_changes_the_key() -> None:
    other_image = minigrid_request()
    other_image["state"]["image"][2][4] = [5, 0, 0]
    variants = [
        other_image,
        minigrid_request(goal="go to the blue key"),
        minigrid_request(history=["left"]),
        minigrid_request(options={"encoding": "natural"}),
        minigrid_request(options={"prompting": "cot"}),
        minigrid_request(options={"abstraction": "subgoal"}),
        minigrid_request(state={**minigrid_request()["state"], "direction": 0}),
    ]
    keys = {key_of(v) for v in variants}
    keys |= {
        key_of(minigrid_request(), model_id="other"),
        key_of(minigrid_request(), template_version="v2"),
        key_of(minigrid_request(), decoding={"temperature": 0.7}),
    }
    assert GOLDEN not in keys
    assert len(keys) == len(variants) + 3


def test_canonical_json_sorts_keys_and_drops_white_space() -> None:
    from hintrl_schemas.cache_key import canonical_json

    assert canonical_json({"b": [1, 2], "a": {"y": "é", "x": None}}) == (
        '{"a":{"x":null,"y":"é"},"b":[1,2]}'.encode()
    )


def test_the_template_and_the_domain_rule_versions_both_change_the_key(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from hint_server import prompts
    from hint_server.app import create_app
    from hint_server.domains import SERVER_DOMAINS
    from hint_server.settings import Settings
    from hintrl_schemas import DOMAINS

    spec = DOMAINS["minigrid"]
    request = single.validate_python(minigrid_request())
    service = create_app(Settings()).state.service
    served = service.key_for(request)
    assert served == key_of(minigrid_request(), template_version=prompts.template_version(spec))

    versions = {prompts.template_version(spec)}
    monkeypatch.setattr(prompts, "TEMPLATE_VERSION", "v-next")
    versions.add(prompts.template_version(spec))
    monkeypatch.setattr(type(SERVER_DOMAINS["minigrid"]), "rule_version", "next")
    versions.add(prompts.template_version(spec))
    assert len(versions) == 3
    assert len({key_of(minigrid_request(), template_version=v) for v in versions}) == 3
