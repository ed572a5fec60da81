"""The embedded model's fast path answers as its exact path does.

The real Gemma 3 270M with the tuned adapter (``models/minigrid-relative``), on fixed states
the BabyAI bot visits: the fast path (every answer scored in the prompt's own pass, bfloat16
products where the CPU has them) must pick the exact path's answer on at least 97% of them,
and in float32 it must give the exact path's distribution up to rounding.
"""

from __future__ import annotations

import asyncio
from collections.abc import Iterator
from pathlib import Path

import pytest
from pydantic import TypeAdapter

from hint_server.backends.base import BackendAnswer, BackendRequest
from hint_server.backends.transformers import TransformersBackend
from hint_server.prompts import render
from hint_server.settings import Settings
from hintrl_schemas import DOMAINS, HintRequest
from rl_trainer.domains.minigrid.evaluate import bot_visits

pytestmark = pytest.mark.slow
ADAPTER = Path(__file__).resolve().parents[2] / "models" / "minigrid-relative"
ENVS = ("BabyAI-GoToObj-v0", "BabyAI-OpenDoor-v0", "BabyAI-PickupLoc-v0")
single = TypeAdapter(HintRequest)
spec = DOMAINS["minigrid"]


def states(options: dict[str, str], per_env: int) -> list[BackendRequest]:
    """Distinct bot states of held-out seeds, ``per_env`` of each env, with ``options``."""
    out: dict[str, BackendRequest] = {}
    for env in ENVS:
        found = 0
        for visit in bot_visits(env, seeds=range(200, 206), max_states=6, history=4):
            request = single.validate_python({**visit.request, "options": options})
            rendered = render(spec, request)
            if rendered.suffix not in out and found < per_env:
                out[rendered.suffix] = BackendRequest(request, spec, rendered)
                found += 1
    return list(out.values())


@pytest.fixture(scope="module")
def tuned() -> Iterator[TransformersBackend]:
    backend = TransformersBackend(
        cache_dir=Settings().model_cache_dir, adapter=ADAPTER, threads=1, fast=False
    )
    asyncio.run(backend.start())  # loaded once for the module, outside any test's loop
    yield backend
    asyncio.run(backend.close())


def answers(
    backend: TransformersBackend, batch: list[BackendRequest], *, fast: bool, precision: str
) -> list[BackendAnswer]:
    backend.fast, backend.precision = fast, precision
    out: list[BackendAnswer] = []
    for start in range(0, len(batch), 8):
        out += backend.answer(batch[start : start + 8])
    return out


@pytest.mark.parametrize("abstraction", ["instruction", "primitive"])
def test_the_fast_path_picks_the_exact_paths_answer(
    tuned: TransformersBackend, abstraction: str
) -> None:
    batch = states({"encoding": "relative", "abstraction": abstraction}, per_env=12)
    assert len(batch) >= 34  # enough that one state is under 3%
    exact = answers(tuned, batch, fast=False, precision="float32")
    fast = answers(tuned, batch, fast=True, precision="auto")
    same = sum(a.text == b.text for a, b in zip(exact, fast, strict=True))
    assert same / len(batch) >= 0.97, [(a.text, b.text) for a, b in zip(exact, fast, strict=True)]
    for a, b in zip(exact, fast, strict=True):
        assert a.candidates is not None
        assert b.candidates is not None
        assert a.candidates.keys() == b.candidates.keys()
        for answer, p in a.candidates.items():
            assert b.candidates[answer] == pytest.approx(p, abs=0.05)


def test_in_float32_the_fast_path_gives_the_exact_distribution(tuned: TransformersBackend) -> None:
    batch = states({"encoding": "relative", "abstraction": "instruction"}, per_env=3)
    exact = answers(tuned, batch, fast=False, precision="float32")
    fast = answers(tuned, batch, fast=True, precision="float32")
    for a, b in zip(exact, fast, strict=True):
        assert a.text == b.text
        assert a.candidates is not None
        assert b.candidates is not None
        for answer, p in a.candidates.items():
            assert b.candidates[answer] == pytest.approx(p, abs=1e-4)


def test_a_row_past_the_sliding_window_takes_the_exact_path(
    tuned: TransformersBackend, monkeypatch: pytest.MonkeyPatch
) -> None:
    batch = states({"encoding": "relative", "abstraction": "instruction"}, per_env=1)
    exact = answers(tuned, batch, fast=False, precision="float32")

    def refused(*args: object) -> None:
        raise AssertionError("the fast pass ran on rows past the window")

    monkeypatch.setattr(tuned, "_window", 8)  # every row reaches past it
    monkeypatch.setattr(tuned, "_score_fast", refused)
    fast = answers(tuned, batch, fast=True, precision="float32")
    assert [a.text for a in fast] == [a.text for a in exact]


def test_bfloat16_answers_get_cache_keys_of_their_own(tuned: TransformersBackend) -> None:
    tuned.fast, tuned.precision = True, "bfloat16"
    assert tuned.decoding["precision"] == "bfloat16"
    tuned.fast, tuned.precision = True, "float32"
    assert "precision" not in tuned.decoding  # float32's keys stay those of the exact path
    tuned.fast, tuned.precision = False, "bfloat16"
    assert "precision" not in tuned.decoding  # the exact path is float32 whatever is asked


def test_the_settings_keep_the_exact_path(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HINT_EMBEDDED_FAST", "false")
    backend = TransformersBackend.from_settings(Settings())
    assert backend.fast is False
    with pytest.raises(ValueError, match="precision"):
        TransformersBackend(cache_dir=Path(), precision="float16")


def test_workers_split_the_batch_and_answer_as_one_pass(tuned: TransformersBackend) -> None:
    batch = states({"encoding": "relative", "abstraction": "instruction"}, per_env=3)
    tuned.workers = 1
    whole = answers(tuned, batch, fast=True, precision="float32")
    tuned.workers = 3
    try:
        split = answers(tuned, batch, fast=True, precision="float32")
    finally:
        tuned.workers = 1
    for a, b in zip(whole, split, strict=True):
        assert a.text == b.text
        assert a.candidates is not None
        assert b.candidates is not None
        for answer, p in a.candidates.items():
            assert b.candidates[answer] == pytest.approx(p, abs=1e-4)
