"""hint-tune end to end on a tiny set: collect → train → hint-server --adapter → hint-eval.

It uses the real embedded model (as tests/integration/test_model_backends.py does) and
checks that the adapter changes the answers it was trained on, toward the teacher's, and
that the server, with the adapter merged, answers as training scored it.
"""

from __future__ import annotations

import json
from pathlib import Path

import httpx
import pytest

from hint_tune.collect import CollectArgs, collect
from hint_tune.data import read_examples
from hint_tune.train import TuneArgs, train
from hintrl_schemas import Prompting
from rl_trainer.core.local_server import local_hint_server
from rl_trainer.domains.minigrid.evaluate import bot_visits, evaluate_and_write
from rl_trainer.evaluation.cli import EvalArgs

pytestmark = pytest.mark.slow
ENV = "BabyAI-GoToObj-v0"
SEED = 7
OPTIONS = {"encoding": "tuples", "prompting": "zero_shot", "abstraction": "primitive"}


def tune_args(**changes: object) -> TuneArgs:
    return TuneArgs(encoding="tuples", prompting="zero_shot", abstraction="primitive", **changes)  # type: ignore[arg-type]


def test_collect_train_serve_evaluate(tmp_path: Path) -> None:
    data, n = collect(
        CollectArgs(
            out=tmp_path / "data.jsonl", envs=(ENV,), seeds=(SEED,), epsilons=(0.0,), max_steps=3
        )
    )
    assert n >= 2
    adapter = tmp_path / "adapter"
    manifest = train(
        tune_args(
            data=(data,),
            out=adapter,
            held_out=0,
            batch_size=n,
            epochs=3,
            lr=1e-2,
            last_layers=2,
            progress=False,
        )
    )
    assert manifest["steps"] == 3
    assert manifest["examples"]["train"] == n
    assert json.loads((adapter / "manifest.json").read_text())["options"] == OPTIONS
    assert (adapter / "adapter_model.safetensors").stat().st_size < 10 * 1024 * 1024

    # The adapter changed the answers on the states it was trained on, toward the bot's.
    assert manifest["train_agreement"] > manifest["train_agreement_base"]
    examples = list(read_examples([data]))
    taught = [e.action for e in examples]

    with local_hint_server(
        ["--backend", "transformers", "--adapter", str(adapter), "--torch-threads", "2"]
    ) as url:
        ready = httpx.get(f"{url}/readyz").json()
        assert ready["adapter"].startswith("lora-adapter@")
        args = EvalArgs(
            envs=(ENV,),
            seeds=(SEED,),
            max_states=3,
            encodings=("tuples",),
            promptings=(Prompting.zero_shot,),
            abstractions=("primitive",),
            out=tmp_path / "eval",
        )
        visits = bot_visits(ENV, args.env_seeds(), args.max_states, args.history)
        with httpx.Client(base_url=url, timeout=120) as client:
            table = evaluate_and_write(client, args, visits)
            tuned = [
                client.post("/v1/hint", json={**e.request, "options": OPTIONS}).json()
                for e in examples
            ]
    assert ready["adapter"] in table  # the evaluated model is the tuned one
    served = [h["action_name"] for h in tuned]
    # Served merged, the adapter answers as it did in training (scored the same way).
    assert sum(a == t for a, t in zip(served, taught, strict=True)) / n == pytest.approx(
        manifest["train_agreement"]
    )
