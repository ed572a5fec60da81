"""``hint-tune train``: a LoRA adapter (peft) on the embedded model or any local HF causal LM.

Each example is rendered by the server's own templates (``hint_server.prompts.render``) in
the options asked for, and tokenized as the transformers backend tokenizes it (the prefix
with BOS, the suffix, then `` answer``), so the model is trained on exactly what it will be
shown. The loss is the cross-entropy of the answer's tokens alone, and the output head
(262k words × 640 for Gemma 3) is applied at those few positions only: a batch is
left-padded, so every answer ends in the last column and ``logits_to_keep`` covers it.

Held-out agreement is measured through ``TransformersBackend`` itself (scoring every
allowed answer, as the server does) on env seeds never trained on; training stops early
when it has not improved for ``--patience`` evaluations. A checkpoint (adapter, optimizer,
step, the RNG states) is written every ``--checkpoint-every`` steps into ``checkpoints/``
of the output folder, each one atomically (a temp folder renamed into place; the last two
kept, as the trainer's: ``rl_trainer.running.checkpoints``), and a run with the same
``--out`` resumes from the newest (it is not HF's ``Trainer``, whose
``resume_from_checkpoint`` does the same for its own loop). The examples' order follows
from the step, and dropout's RNG is restored, so a resumed run takes the steps an
uninterrupted one would have. The output folder is the adapter (safetensors) and
``manifest.json``.
"""

from __future__ import annotations

import json
import logging
import math
import os
import random
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hint_server.backends.base import BackendRequest
from hint_server.backends.model_store import converted_folder, resolve
from hint_server.domains import server_domain
from hint_server.parsing import parse_answer
from hint_server.prompts import render
from hint_tune.data import Example, deduplicated, read_examples, split_by_seed
from hintrl_schemas import DOMAINS
from hintrl_schemas.base import HintRequestBase
from rl_trainer.running import checkpoints
from rl_trainer.running.atomic import save_atomically
from rl_trainer.running.threads import use_threads

if TYPE_CHECKING:
    import torch

log = logging.getLogger(__name__)

MANIFEST = "manifest.json"
CHECKPOINTS = "checkpoints"
"""The checkpoints' folder in the output folder: ``step-<step>`` folders."""
STEP = re.compile(r"step-(\d+)")
LEGACY_CHECKPOINT = "checkpoint"
"""The one checkpoint folder earlier versions rewrote in place; still resumed from."""


@dataclass
class TuneArgs:
    """Fit a LoRA adapter on a tuning set (``hint-tune collect``'s JSON lines)."""

    data: tuple[Path, ...] = (Path("runs/tune/data.jsonl"),)
    out: Path = Path("runs/tune/adapter")
    """The adapter folder (safetensors + manifest.json); a checkpoint inside resumes."""
    model: str | None = None
    """A local HF folder or GGUF; unset: the embedded Gemma 3 270M."""
    model_cache_dir: Path = Path("~/.cache/hintrl/models")
    """Where a GGUF is converted once (the server's --model-cache-dir)."""
    encoding: str = "tuples"
    prompting: str = "zero_shot"
    abstraction: str = "primitive"
    """The prompt options trained for; the server must be asked with the same ones."""
    rank: int = 8
    alpha: int = 16
    dropout: float = 0.05
    target_modules: tuple[str, ...] = ("q_proj", "k_proj", "v_proj", "o_proj")
    last_layers: int | None = 6
    """Adapt only the model's last N layers (unset: all): back-propagation then stops
    there, about half the cost of a step on a CPU."""
    lr: float = 5e-4
    weight_decay: float = 0.0
    batch_size: int = 8
    epochs: float = 3.0
    """Passes over the training split (a fraction stops mid-pass)."""
    held_out: float = 0.1
    """Share of env seeds kept for held-out agreement (never trained on)."""
    held_out_max: int = 200
    """Held-out states scored at each evaluation, at most."""
    eval_every: int = 50
    """Steps between held-out evaluations (and early-stopping checks)."""
    patience: int = 3
    """Evaluations without a better held-out agreement before stopping."""
    checkpoint_every: int = 25
    """Steps between two checkpoints (in the output folder's checkpoints/, the last two
    kept); a run with the same --out resumes from the newest."""
    max_minutes: float | None = None
    """Stop (keeping the best adapter) after this long."""
    seed: int = 0
    threads: int = 2
    """torch CPU threads (0: torch's default, one per core)."""
    device: str = "auto"
    """auto: cuda when there is one."""
    progress: bool = True


@dataclass
class Encoded:
    """One example as token ids, and what scoring it needs."""

    prefix_ids: list[int]
    """The static prefix, with BOS (the backend's KV-cached part)."""
    rest_ids: list[int]
    """The suffix, then the answer."""
    answer_len: int
    backend_request: BackendRequest
    action: str

    @property
    def ids(self) -> list[int]:
        return self.prefix_ids + self.rest_ids


@dataclass
class Progress:
    step: int = 0
    best_agreement: float = -1.0
    best_step: int = 0
    evals_since_best: int = 0
    history: list[dict[str, float]] = field(default_factory=list)
    seconds: float = 0.0


def request_with_options(example: Example, args: TuneArgs) -> HintRequestBase:
    spec = DOMAINS[example.request["domain"]]
    options = {
        "encoding": args.encoding,
        "prompting": args.prompting,
        "abstraction": args.abstraction,
    }
    model = spec.request_model.model_validate({**example.request, "options": options})
    assert isinstance(model, HintRequestBase)
    return model


def answer_for(example: Example, request: HintRequestBase) -> str | None:
    """The answer to train on, in the request's abstraction; None when none fits.

    A teacher's own answer under the same options is taken as it is. Otherwise the answer
    is the allowed one that means the teacher's action here, the domain's rule's answer
    first when it does (an action name itself in the primitive abstraction).
    """
    if example.answer is not None and example.options == request.options.model_dump(mode="json"):
        return example.answer
    domain = server_domain(request.domain)
    candidates = list(domain.candidates(request))
    preferred = domain.mock_rule(request)
    ordered = [preferred, *candidates] if preferred in candidates else candidates
    for candidate in ordered:
        if domain.to_action(request, candidate) == example.action:
            return candidate
    return None


def encode(examples: Sequence[Example], args: TuneArgs, tokenizer: Any) -> list[Encoded]:
    """Render and tokenize each example as the transformers backend will; an example with
    no answer in the trained abstraction is left out."""
    out = []
    for example in examples:
        request = request_with_options(example, args)
        answer = answer_for(example, request)
        if answer is None:
            continue
        spec = DOMAINS[request.domain]
        prompt = render(spec, request)
        prefix_ids = tokenizer(prompt.prefix, add_special_tokens=True).input_ids
        suffix_ids = tokenizer(prompt.suffix, add_special_tokens=False).input_ids
        answer_ids = tokenizer(" " + answer, add_special_tokens=False).input_ids
        out.append(
            Encoded(
                list(prefix_ids),
                list(suffix_ids) + list(answer_ids),
                len(answer_ids),
                BackendRequest(request, spec, prompt),
                example.action,
            )
        )
    return out


def _left_pad(rows: Sequence[Sequence[int]], pad_id: int) -> tuple[torch.Tensor, torch.Tensor]:
    import torch

    width = max(len(r) for r in rows)
    ids = torch.full((len(rows), width), pad_id, dtype=torch.long)
    mask = torch.zeros((len(rows), width), dtype=torch.long)
    for i, row in enumerate(rows):
        if row:
            ids[i, width - len(row) :] = torch.tensor(row)
            mask[i, width - len(row) :] = 1
    return ids, mask


def answer_loss(model: Any, batch: Sequence[Encoded], pad_id: int) -> torch.Tensor:
    """Mean cross-entropy of the answers' tokens, the head applied at those positions only.

    (Running the shared prefix once and back-propagating through the last tokens alone
    was tried: on a CPU, continuing from a KV cache cost more than the whole batch.)
    """
    import torch
    import torch.nn.functional as F

    device = next(model.parameters()).device
    longest = max(e.answer_len for e in batch)
    ids, mask = _left_pad([e.ids for e in batch], pad_id)
    ids, mask = ids.to(device), mask.to(device)
    positions = (mask.cumsum(1) - 1).clamp(min=0)
    logits = model(
        input_ids=ids,
        attention_mask=mask,
        position_ids=positions,
        use_cache=False,
        logits_to_keep=longest + 1,
    ).logits[:, :-1]  # position t predicts token t + 1: these predict the last `longest`
    targets = ids[:, -longest:]
    keep = torch.zeros_like(targets, dtype=torch.bool)
    for row, e in enumerate(batch):
        keep[row, longest - e.answer_len :] = True
    return F.cross_entropy(logits[keep].float(), targets[keep])


def agreement(backend: Any, items: Sequence[Encoded], batch_size: int = 16) -> float:
    """Share of ``items`` whose served hint (the best-scored allowed answer, mapped to an
    action) is the teacher's action."""
    if not items:
        return float("nan")
    backend.forget_prefixes()  # computed with other weights
    hits = 0
    for start in range(0, len(items), batch_size):
        chunk = items[start : start + batch_size]
        answers = backend.answer([e.backend_request for e in chunk])
        for e, answer in zip(chunk, answers, strict=True):
            request = e.backend_request
            proposal = parse_answer(request.domain, request.request, answer)
            hits += proposal is not None and proposal.action_name == e.action
    return hits / len(items)


RNG_FILE = "rng.pt"


def last_checkpoint(out: Path) -> Path | None:
    """The newest whole checkpoint in ``out`` (a folder with its progress), or the folder an
    earlier version kept, or None."""
    for folder in reversed(checkpoints.all_checkpoints(out / CHECKPOINTS, STEP)):
        if (folder / "progress.json").exists() and (folder / "adapter_config.json").exists():
            return folder
    legacy = out / LEGACY_CHECKPOINT
    return legacy if (legacy / "progress.json").exists() else None


def save_adapter(model: Any, out: Path) -> None:
    """``model.save_pretrained(out)``, each file replaced in one step: a kill mid-write
    leaves the last best adapter whole."""
    out.mkdir(parents=True, exist_ok=True)
    for left in out.glob(".adapter-*"):  # a killed save's scratch: not part of the adapter
        shutil.rmtree(left, ignore_errors=True)
    with tempfile.TemporaryDirectory(prefix=".adapter-", dir=out) as scratch:
        model.save_pretrained(scratch)
        for written in Path(scratch).iterdir():
            if written.is_file():
                os.replace(written, out / written.name)


def _load_adapter(model: Any, folder: Path) -> None:
    from peft import set_peft_model_state_dict
    from safetensors.torch import load_file

    set_peft_model_state_dict(model, load_file(folder / "adapter_model.safetensors"))


def _last(model: Any, n: int | None) -> list[int] | None:
    if n is None:
        return None
    layers = int(model.config.num_hidden_layers)
    return list(range(max(0, layers - n), layers))


def _commit() -> str:
    try:
        return subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _file_digest(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def _seeds(examples: Sequence[Example]) -> dict[str, list[int]]:
    by_env: dict[str, set[int]] = {}
    for e in examples:
        by_env.setdefault(e.env_id, set()).add(e.seed)
    return {env: sorted(seeds) for env, seeds in sorted(by_env.items())}


def train(args: TuneArgs) -> dict[str, Any]:
    """Fit, evaluate, save; returns the manifest."""
    import torch
    from peft import LoraConfig, PeftModel, get_peft_model
    from tqdm import tqdm
    from transformers import AutoModelForCausalLM, AutoTokenizer

    from hint_server.backends.transformers import TransformersBackend

    started = time.perf_counter()
    use_threads(args.threads)
    random.seed(args.seed)
    torch.manual_seed(args.seed)
    device = args.device
    if device == "auto":
        device = "cuda" if torch.cuda.is_available() else "cpu"
    source = resolve(args.model)
    folder = converted_folder(source, args.model_cache_dir.expanduser())
    tokenizer = AutoTokenizer.from_pretrained(folder)
    base: Any = AutoModelForCausalLM.from_pretrained(folder, dtype=torch.float32)
    base = base.to(device)
    pad_id = tokenizer.pad_token_id or tokenizer.eos_token_id or 0

    examples = deduplicated(read_examples(args.data))
    train_examples, test_examples = split_by_seed(examples, args.held_out)
    train_set = encode(train_examples, args, tokenizer)
    test_set = encode(test_examples, args, tokenizer)
    random.Random(args.seed).shuffle(test_set)
    test_set = test_set[: args.held_out_max]
    if not train_set:
        raise SystemExit("no training example has an answer in this abstraction")

    checkpoint = last_checkpoint(args.out)
    progress = Progress()
    if checkpoint is not None:
        model: Any = PeftModel.from_pretrained(base, checkpoint, is_trainable=True)
        progress = Progress(**json.loads((checkpoint / "progress.json").read_text()))
        log.info("resuming", extra={"step": progress.step, "checkpoint": str(checkpoint)})
    else:
        config = LoraConfig(
            r=args.rank,
            lora_alpha=args.alpha,
            lora_dropout=args.dropout,
            target_modules=list(args.target_modules),
            layers_to_transform=_last(base, args.last_layers),
            task_type="CAUSAL_LM",
        )
        model = get_peft_model(base, config)
    trainable = [p for p in model.parameters() if p.requires_grad]
    optimizer = torch.optim.AdamW(trainable, lr=args.lr, weight_decay=args.weight_decay)
    if checkpoint is not None and (checkpoint / "optimizer.pt").exists():
        optimizer.load_state_dict(torch.load(checkpoint / "optimizer.pt", weights_only=True))

    steps_per_epoch = math.ceil(len(train_set) / args.batch_size)
    total_steps = max(1, math.ceil(args.epochs * steps_per_epoch))
    scorer = TransformersBackend.from_loaded(model, tokenizer, model_id=source.model_id + "+tuning")

    def evaluate(items: Sequence[Encoded] = test_set) -> float:
        model.eval()
        value = agreement(scorer, items)
        model.train()
        return value

    # How well the states trained on are fit, before and after: what the adapter changed.
    fit_set = train_set[: args.held_out_max]
    with model.disable_adapter():
        fit_base = evaluate(fit_set) if progress.step == 0 else None

    base_agreement: float | None = None
    if progress.step == 0 and test_set:
        with model.disable_adapter():
            base_agreement = evaluate()
        progress.history.append({"step": 0, "held_out_agreement": base_agreement})
    elif progress.history:
        base_agreement = progress.history[0]["held_out_agreement"]

    def save_checkpoint() -> None:
        def write(folder: Path) -> None:
            model.save_pretrained(folder)
            torch.save(optimizer.state_dict(), folder / "optimizer.pt")
            torch.save(checkpoints.rng_state(), folder / RNG_FILE)
            (folder / "progress.json").write_text(json.dumps(asdict(progress)))

        folder = args.out / CHECKPOINTS
        save_atomically(folder / f"step-{progress.step:09d}", write)
        checkpoints.prune(folder, name=STEP)

    def save_best() -> None:
        save_adapter(model, args.out)

    if checkpoint is not None and (checkpoint / RNG_FILE).exists():
        # Last: loading the model and evaluating drew from them. Dropout then draws as the
        # uninterrupted run's did.
        checkpoints.set_rng_state(torch.load(checkpoint / RNG_FILE, weights_only=False))
    model.train()
    resumed_seconds = progress.seconds
    loop_started = time.perf_counter()
    bar = tqdm(total=total_steps, initial=progress.step, disable=not args.progress, unit="step")
    stopped = "epochs"
    recent: list[float] = []
    while progress.step < total_steps:
        epoch, offset = divmod(progress.step, steps_per_epoch)
        order = list(range(len(train_set)))
        random.Random(args.seed + epoch).shuffle(order)  # the same order when resumed
        chunk = order[offset * args.batch_size : (offset + 1) * args.batch_size]
        loss = answer_loss(model, [train_set[i] for i in chunk], pad_id)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()  # type: ignore[no-untyped-call]
        optimizer.step()
        progress.step += 1
        recent = [*recent[-19:], loss.item()]
        bar.update(1)
        bar.set_postfix(loss=f"{sum(recent) / len(recent):.3f}")
        progress.seconds = resumed_seconds + time.perf_counter() - loop_started
        if test_set and (progress.step % args.eval_every == 0 or progress.step == total_steps):
            value = evaluate()
            progress.history.append(
                {"step": progress.step, "held_out_agreement": value, "loss": recent[-1]}
            )
            log.info("held-out", extra={"step": progress.step, "agreement": value})
            bar.write(f"step {progress.step}: held-out agreement {value:.3f}")
            if value > progress.best_agreement:
                progress.best_agreement, progress.best_step = value, progress.step
                progress.evals_since_best = 0
                save_best()
            else:
                progress.evals_since_best += 1
                if progress.evals_since_best >= args.patience:
                    stopped = "early"
                    break
        if progress.step % args.checkpoint_every == 0:
            save_checkpoint()
        if args.max_minutes is not None and progress.seconds > 60 * args.max_minutes:
            stopped = "time"
            break
    bar.close()
    save_checkpoint()
    if test_set:
        _load_adapter(model, args.out)  # the best one, which the manifest describes
    else:
        save_best()
    fit_after = evaluate(fit_set)

    manifest = {
        "base_model": source.model_id,
        "base_path": str(source.path),
        "options": {
            "encoding": args.encoding,
            "prompting": args.prompting,
            "abstraction": args.abstraction,
        },
        "lora": {
            "rank": args.rank,
            "alpha": args.alpha,
            "dropout": args.dropout,
            "target_modules": list(args.target_modules),
            "last_layers": args.last_layers,
        },
        "data": [
            {"path": str(p), "sha256_16": _file_digest(p), "lines": sum(1 for _ in p.open())}
            for p in args.data
        ],
        "examples": {"train": len(train_set), "held_out": len(test_set)},
        "train_seeds": _seeds(train_examples),
        "held_out_seeds": _seeds(test_examples),
        "seed": args.seed,
        "hyper": {
            "lr": args.lr,
            "batch_size": args.batch_size,
            "epochs": args.epochs,
            "weight_decay": args.weight_decay,
        },
        "steps": progress.step,
        "best_step": progress.best_step,
        "stopped": stopped,
        "train_agreement_base": fit_base,
        "train_agreement": fit_after,
        "held_out_agreement_base": base_agreement,
        "held_out_agreement": progress.best_agreement if test_set else None,
        "history": progress.history,
        "train_seconds": round(progress.seconds, 1),
        "wall_seconds": round(time.perf_counter() - started, 1),
        "device": device,
        "threads": args.threads,
        "command": " ".join(["hint-tune", *sys.argv[1:]]),
        "commit": _commit(),
    }
    (args.out / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n")
    return manifest
