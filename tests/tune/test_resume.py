"""``hint-tune train`` stopped after some steps and run again with the same ``--out``: it goes
on from its newest checkpoint and ends with the adapter an uninterrupted run trains.

A tiny random model with the embedded model's tokenizer (2 layers of width 32) keeps it to
seconds; the order of the examples follows from the step and dropout's RNG is restored, so
the two adapters are equal.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from hint_tune.collect import CollectArgs, collect
from hint_tune.train import CHECKPOINTS, STEP, TuneArgs, last_checkpoint, train
from rl_trainer.running import checkpoints

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from transformers import AutoConfig, AutoModelForCausalLM, AutoTokenizer

    from hint_server.backends.model_store import ModelUnavailable, converted_folder, resolve

    try:
        source = converted_folder(resolve(None), Path("~/.cache/hintrl/models").expanduser())
    except ModelUnavailable as exc:
        pytest.skip(str(exc))
    config = AutoConfig.from_pretrained(source)
    config.num_hidden_layers, config.hidden_size, config.intermediate_size = 2, 32, 64
    config.num_attention_heads, config.num_key_value_heads, config.head_dim = 2, 1, 16
    if getattr(config, "layer_types", None):
        config.layer_types = config.layer_types[:2]
    folder = tmp_path_factory.mktemp("tiny-model")
    AutoModelForCausalLM.from_config(config).save_pretrained(folder)  # type: ignore[no-untyped-call]
    AutoTokenizer.from_pretrained(source).save_pretrained(folder)
    return folder


def tune(data: Path, model: Path, out: Path, epochs: int) -> dict[str, object]:
    args = TuneArgs(
        data=(data,),
        out=out,
        model=str(model),
        held_out=0,
        batch_size=2,
        epochs=epochs,
        lr=1e-2,
        dropout=0.3,  # draws from torch's RNG at every step
        last_layers=2,
        checkpoint_every=1,
        threads=1,
        device="cpu",
        progress=False,
    )
    return train(args)


def adapter(out: Path) -> dict[str, Any]:
    from safetensors.torch import load_file

    return dict(load_file(out / "adapter_model.safetensors"))


def test_a_stopped_tuning_run_resumes_from_its_last_checkpoint(
    tmp_path: Path, tiny_model: Path
) -> None:
    import torch

    data, n = collect(
        CollectArgs(
            out=tmp_path / "data.jsonl",
            envs=("BabyAI-GoToObj-v0",),
            seeds=(7,),
            epsilons=(0.0,),
            max_steps=4,
        )
    )
    assert n >= 4  # two steps an epoch
    whole = tune(data, tiny_model, tmp_path / "whole", epochs=2)
    stopped = tune(data, tiny_model, tmp_path / "resumed", epochs=1)  # then the machine went
    assert stopped["steps"] == 2
    resumed = tune(data, tiny_model, tmp_path / "resumed", epochs=2)
    assert resumed["steps"] == whole["steps"] == 4
    ours, theirs = adapter(tmp_path / "resumed"), adapter(tmp_path / "whole")
    assert ours.keys() == theirs.keys()
    for key, value in ours.items():
        assert torch.equal(value, theirs[key]), key
    kept = checkpoints.all_checkpoints(tmp_path / "resumed" / CHECKPOINTS, STEP)
    assert [p.name for p in kept] == ["step-000000003", "step-000000004"]
    assert last_checkpoint(tmp_path / "resumed") == kept[-1]
