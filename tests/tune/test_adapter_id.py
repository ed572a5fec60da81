"""The served adapter's identity: its content hash in the model id (so in every cache key),
and /readyz and /v1/prompt naming it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from hint_server.backends.model_store import ModelUnavailable, adapter_id
from hint_server.backends.transformers import TransformersBackend
from hint_server.settings import Settings
from tests.helpers import RecordingBackend, minigrid_request


def fake_adapter(folder: Path, weights: bytes) -> Path:
    folder.mkdir()
    (folder / "adapter_config.json").write_text('{"r": 8}')
    (folder / "adapter_model.safetensors").write_bytes(weights)
    return folder


def test_the_adapters_content_names_it_and_joins_the_model_id(tmp_path: Path) -> None:
    adapter = fake_adapter(tmp_path / "hinter", b"weights-1")
    first = adapter_id(adapter)
    assert first.startswith("lora-hinter@")
    backend = TransformersBackend(cache_dir=tmp_path, adapter=adapter)
    base = TransformersBackend(cache_dir=tmp_path)
    assert backend.model_id == f"{base.model_id}+{first}"
    (adapter / "adapter_model.safetensors").write_bytes(b"weights-2")  # retrained
    assert adapter_id(adapter) != first


def test_a_folder_without_an_adapter_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ModelUnavailable, match=r"adapter_model\.safetensors"):
        adapter_id(tmp_path)


async def test_readyz_and_prompt_name_the_adapter(make_client: Any) -> None:
    backend = RecordingBackend(model_id="base+lora-hinter@0123456789ab")
    backend.adapter_name = "lora-hinter@0123456789ab"  # type: ignore[attr-defined]
    async with make_client(Settings(), backend=backend) as client:
        ready = (await client.get("/readyz")).json()
        prompt = (await client.post("/v1/prompt", json=minigrid_request())).json()
    assert ready["adapter"] == prompt["adapter"] == "lora-hinter@0123456789ab"
    assert prompt["model_id"].endswith("+lora-hinter@0123456789ab")


async def test_without_an_adapter_they_say_none(make_client: Any) -> None:
    async with make_client(Settings(), backend=RecordingBackend()) as client:
        assert (await client.get("/readyz")).json()["adapter"] is None
        assert (await client.post("/v1/prompt", json=minigrid_request())).json()["adapter"] is None


def test_calibration_enters_the_cache_key_only_when_on(tmp_path: Path) -> None:
    plain = TransformersBackend(cache_dir=tmp_path)
    calibrated = TransformersBackend(cache_dir=tmp_path, calibrate=True)
    assert "calibrate" not in plain.decoding  # the keys of uncalibrated hints stay as they were
    assert calibrated.decoding == {**plain.decoding, "calibrate": "contextual"}
