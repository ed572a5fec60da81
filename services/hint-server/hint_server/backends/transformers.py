"""The transformers backend: an in-process causal LM that answers by scoring.

It never generates an answer to parse. Each allowed answer (the actions, or in the request's
abstraction its subgoals or instructions) is scored by the log-probability the model gives
its tokens after the prompt's ``Answer:``; the best one is the answer, and the softmax over
them, summed per primitive action, is the distribution. So every answer is valid.

Batches are left-padded, so each prompt's answer position is the last column and only its
logits are computed; answers of several tokens continue from the prompt's own KV cache.
The prompt's static prefix (task, legend, worked examples) is run once; its KV cache is
kept and copied under every batch that shares it.
Chain-of-thought prompts first generate a bounded reasoning, then are scored the same way.

The fast path (the default; ``--no-embedded-fast`` keeps the exact one) scores every allowed
answer in the prompt's own forward pass: each answer's tokens follow the prompt in its row,
an attention mask keeps them from seeing each other's, and only the positions that score a
token go through the output layer. On a CPU with native bfloat16 (AVX512-BF16, AMX) its
matrix products run in bfloat16 while norms, softmax and the residual stream stay float32.
On a CPU it splits a batch over single-threaded workers (``--embedded-workers``, default the
torch thread count) instead of one multi-threaded pass, which stalls on shared cores.

A LoRA adapter (``--adapter``, made by ``hint-tune train``) is merged into the weights at
load, so the tuned model answers as fast as the base; the adapter's hash joins the model id,
and so every cache key.

torch and transformers are imported in ``start``, so the server with another backend never
loads them.
"""

from __future__ import annotations

import asyncio
import copy
import inspect
import logging
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

from cachetools import LRUCache

from hint_server.backends.base import BackendAnswer, BackendRequest
from hint_server.backends.model_store import adapter_id, converted_folder, resolve
from hint_server.domains import SERVER_DOMAINS, server_domain
from hint_server.parsing import action_distribution
from hint_server.prompts import ANSWER_LEAD, render
from hint_server.settings import Settings
from hintrl_schemas import DOMAINS, HintSource, Prompting

if TYPE_CHECKING:
    import torch

log = logging.getLogger(__name__)

CONTENT_FREE = "N/A"
"""What stands for the state and the goal in contextual calibration's content-free prompt."""


PRECISIONS = ("auto", "float32", "bfloat16")
"""The fast path's matrix products: auto is bfloat16 on a CPU with native bfloat16 and a
float32 model, float32 elsewhere."""

SCORE_CHUNK = 256
"""Positions per output-layer product: bounds the logits' memory (256 x 262,144 floats)."""


@dataclass
class Work:
    """What the scoring passes computed and where their time went, since the last reset:
    the figures of the roofline benchmark (``benchmarks/backends.py``)."""

    hints: int = 0
    tokens: int = 0
    """Positions run through the decoder, padding included, the reused static prefix not."""
    scored: int = 0
    """Positions run through the output layer (each a product with the whole vocabulary)."""
    prefix_copy_s: float = 0.0
    forward_s: float = 0.0
    scoring_s: float = 0.0

    def reset(self) -> None:
        for field in fields(self):
            setattr(self, field.name, field.default)


def _flat(wanted: list[list[list[tuple[int, int]]]]) -> list[list[tuple[int, int]]]:
    """Every item's answers, one after another."""
    return [answer for answers in wanted for answer in answers]


class _Rows(NamedTuple):
    """A group's rows for the fast path: tokens, which answer each belongs to (0: the
    prompt), their positions, and each prompt's length."""

    prefix: str
    items: list[_Item]
    rows: list[list[int]]
    groups: list[list[int]]
    positions: list[list[int]]
    prompt_lens: list[int]


def cpu_has_native_bf16() -> bool:
    """Whether this CPU multiplies bfloat16 in hardware (AVX512-BF16 or AMX), so that the
    fast path's bfloat16 products are faster than float32's, not emulated."""
    import torch

    supported = getattr(torch.ops.mkldnn, "_is_mkldnn_bf16_supported", None)
    if supported is None or not supported():
        return False
    try:
        flags = Path("/proc/cpuinfo").read_text()
    except OSError:
        return False
    return any(flag in flags.split() for flag in ("avx512_bf16", "amx_bf16"))


@dataclass
class _Item:
    prefix: str
    suffix_ids: list[int]
    candidates: list[str]
    candidate_ids: list[list[int]]
    reasoning: str = ""


class TransformersBackend:
    source = HintSource.model
    needs_prompt = True

    def __init__(
        self,
        *,
        model: str | None = None,
        cache_dir: Path,
        dtype: str = "auto",
        device: str = "auto",
        threads: int | None = None,
        cot_max_tokens: int = 64,
        prefix_reuse: bool = True,
        max_rows: int = 64,
        adapter: Path | None = None,
        calibrate: bool = False,
        fast: bool = True,
        precision: str = "auto",
        workers: int | None = None,
    ) -> None:
        if precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {PRECISIONS}, not {precision!r}")
        self._model_arg = model
        self.adapter = adapter
        self.calibrate = calibrate
        self._calibration: LRUCache[tuple[str, str], list[float]] = LRUCache(maxsize=4096)
        self._cache_dir = cache_dir
        self._dtype_name = dtype
        self._device_name = device
        self._threads = threads
        self.cot_max_tokens = cot_max_tokens
        self.prefix_reuse = prefix_reuse
        self.max_rows = max_rows
        self.fast = fast
        self.precision = precision
        self._workers_arg = workers
        self.workers = workers or 1
        self._pool: ThreadPoolExecutor | None = None
        self._pool_size = 0
        self.work = Work()
        self._work_lock = threading.Lock()
        self.model_id = resolve(model).model_id
        self.adapter_name = adapter_id(adapter) if adapter is not None else None
        if self.adapter_name is not None:
            self.model_id += f"+{self.adapter_name}"
        self._ready = False
        self._lock = threading.Lock()  # one forward pass at a time, whatever the batcher does
        # Keyed on the precision too: a bfloat16 pass needs its prefix's KV in bfloat16.
        self._prefixes: LRUCache[tuple[bool, str], tuple[int, Any]] = LRUCache(maxsize=32)
        self._head_bf16: Any = None  # the output layer's weight in bfloat16, made at first use
        self._native_bf16 = False
        self._model: Any = None
        self._tokenizer: Any = None

    @classmethod
    def from_settings(cls, settings: Settings) -> TransformersBackend:
        return cls(
            model=settings.model,
            cache_dir=settings.model_cache_dir,
            dtype=settings.torch_dtype,
            device=settings.torch_device,
            threads=settings.torch_threads,
            cot_max_tokens=settings.cot_max_tokens,
            prefix_reuse=settings.prefix_reuse,
            adapter=settings.adapter,
            calibrate=settings.calibrate,
            fast=settings.embedded_fast,
            precision=settings.embedded_precision,
            workers=settings.embedded_workers,
        )

    @classmethod
    def from_loaded(
        cls, model: Any, tokenizer: Any, *, model_id: str, cot_max_tokens: int = 64
    ) -> TransformersBackend:
        """A backend over a model already in memory (``hint-tune`` scores its held-out split
        with the model it is training, exactly as the server would: the same path, and
        bfloat16 products where the server would have them)."""
        backend = cls(cache_dir=Path(), cot_max_tokens=cot_max_tokens)
        backend.model_id = model_id
        backend._attach(model, tokenizer)
        backend._ready = True
        return backend

    def forget_prefixes(self) -> None:
        """Drop the prefixes' KV caches: needed after the weights changed."""
        self._prefixes.clear()
        self._calibration.clear()
        self._head_bf16 = None

    @property
    def decoding(self) -> Mapping[str, Any]:
        # How answers are chosen; prefix reuse is left out: it changes speed, not answers.
        decoding: dict[str, Any] = {"method": "score", "cot_max_tokens": self.cot_max_tokens}
        if self.calibrate:  # only when on, so that the keys of uncalibrated hints stay
            decoding["calibrate"] = "contextual"
        if self._bf16:  # bfloat16 may flip a near tie: its answers get keys of their own
            decoding["precision"] = "bfloat16"
        return decoding

    @property
    def _bf16(self) -> bool:
        """Whether the fast path's products run in bfloat16 (resolved once the model is in)."""
        if not self.fast or self.precision == "float32":
            return False
        return self.precision == "bfloat16" or self._native_bf16

    @property
    def ready(self) -> bool:
        return self._ready

    async def start(self) -> None:
        await asyncio.to_thread(self._load)
        await asyncio.to_thread(self._warm_up)
        self._ready = True

    def _warm_up(self) -> None:
        # The first call pays for the default prompt prefix's KV cache and torch's first
        # kernels (about a second here): pay it before /readyz says ready.
        for name, domain in SERVER_DOMAINS.items():
            spec = DOMAINS[name]
            for example in domain.examples()[:1]:
                self.answer([BackendRequest(example, spec, render(spec, example))])

    async def close(self) -> None:
        self._ready = False
        self._model = None
        self._prefixes.clear()
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def count_tokens(self, text: str) -> int | None:
        if self._tokenizer is None:
            return None
        return len(self._tokenizer(text, add_special_tokens=True).input_ids)

    async def propose(self, batch: Sequence[BackendRequest]) -> list[BackendAnswer]:
        return await asyncio.to_thread(self.answer, batch)

    # Loading ---------------------------------------------------------------------------------

    def _load(self) -> None:
        import torch
        from transformers import AutoModelForCausalLM, AutoTokenizer

        if self._threads:
            torch.set_num_threads(self._threads)
        device = self._device_name
        if device == "auto":
            device = "cuda" if torch.cuda.is_available() else "cpu"
        if self.fast and device == "cpu":
            # Each worker one torch thread, on its share of the batch: on cores that other
            # processes share, a multi-threaded product waits for its slowest thread at every
            # step (measured: 2 threads answered 4.7x slower than 1 at a load average of 11),
            # where independent workers each go on at their own pace.
            self.workers = self._workers_arg or torch.get_num_threads()
            if self.workers > 1:
                torch.set_num_threads(1)
        dtype = {"auto": torch.float32 if device == "cpu" else torch.bfloat16}.get(
            self._dtype_name, getattr(torch, self._dtype_name, None)
        )
        if not isinstance(dtype, torch.dtype):
            raise ValueError(f"unknown dtype {self._dtype_name!r}")
        folder = converted_folder(resolve(self._model_arg), self._cache_dir)
        tokenizer = AutoTokenizer.from_pretrained(folder)
        model: Any = AutoModelForCausalLM.from_pretrained(folder, dtype=dtype)
        if self.adapter is not None:
            from peft import PeftModel

            # Merged, not wrapped: the tuned model then costs what the base does per hint.
            model = PeftModel.from_pretrained(model, self.adapter).merge_and_unload()
        self._attach(model.to(device).eval(), tokenizer)
        log.info("model loaded", extra={"model_id": self.model_id, "device": device})

    def _attach(self, model: Any, tokenizer: Any) -> None:
        import torch

        self._model = model
        self._tokenizer = tokenizer
        self._device = next(model.parameters()).device
        self._native_bf16 = (
            self._device.type == "cpu"
            and next(model.parameters()).dtype == torch.float32
            and cpu_has_native_bf16()
        )
        self._pad_id = tokenizer.pad_token_id or tokenizer.eos_token_id or 0
        # transformers 5.x renamed past_key_values to cache (the old name warns, then goes).
        base = model.get_base_model() if hasattr(model, "get_base_model") else model
        forward = inspect.signature(base.forward).parameters
        self._cache_arg = "cache" if "cache" in forward else "past_key_values"
        self._decoder = base.get_decoder()
        self._head = base.get_output_embeddings()
        self._softcap = getattr(base.config, "final_logit_softcapping", None)
        self._window = getattr(base.config, "sliding_window", None)
        self._bool_mask = getattr(base.config, "_attn_implementation", "") != "eager"

    # Answering -------------------------------------------------------------------------------

    def answer(self, batch: Sequence[BackendRequest]) -> list[BackendAnswer]:
        import torch

        with self._lock, torch.inference_mode():
            self.work.hints += len(batch)
            items = [self._item(request) for request in batch]
            cot = [i for i, r in enumerate(batch) if r.request.options.prompting is Prompting.cot]
            if cot:
                self._reason([items[i] for i in cot])
            scores = self._scores(items)
            if self.calibrate:
                priors = self._priors(batch, items)
                scores = [
                    [s - p for s, p in zip(row, prior, strict=True)]
                    for row, prior in zip(scores, priors, strict=True)
                ]
            return [
                self._answer_of(request, item, s)
                for request, item, s in zip(batch, items, scores, strict=True)
            ]

    def _scores(self, items: Sequence[_Item]) -> list[list[float]]:
        scores: list[list[float]] = [[] for _ in items]
        by_prefix: dict[str, list[int]] = {}
        for i, item in enumerate(items):
            by_prefix.setdefault(item.prefix, []).append(i)
        for prefix, members in by_prefix.items():
            group = [items[i] for i in members]
            with self._autocast():
                fast = self._fast_rows(prefix, group) if self.fast else None
                found = self._score(prefix, group) if fast is None else self._score_split(fast)
            for i, item_scores in zip(members, found, strict=True):
                scores[i] = item_scores
        return scores

    def _score_split(self, fast: _Rows) -> list[list[float]]:
        """The fast pass on up to ``workers`` contiguous shares of the group at once."""
        import torch

        shares = min(self.workers, len(fast.items))
        if shares <= 1:
            return self._score_fast(fast)
        if self.prefix_reuse:
            self._prefix_cache(fast.prefix)  # made once, before the workers read it
        if self._bf16 and self._head_bf16 is None:
            self._head_bf16 = self._head.weight.detach().to(torch.bfloat16)
        if self._pool is None or self._pool_size < shares:
            if self._pool is not None:
                self._pool.shutdown()
            self._pool = ThreadPoolExecutor(max_workers=shares, thread_name_prefix="embedded")
            self._pool_size = shares
        size = -(-len(fast.items) // shares)
        parts = [
            _Rows(
                fast.prefix,
                fast.items[s : s + size],
                fast.rows[s : s + size],
                fast.groups[s : s + size],
                fast.positions[s : s + size],
                fast.prompt_lens[s : s + size],
            )
            for s in range(0, len(fast.items), size)
        ]
        bf16 = self._bf16

        def run(part: _Rows) -> list[list[float]]:
            # Inference mode and autocast are per thread: each worker enters its own.
            with torch.inference_mode():
                if bf16:
                    with torch.autocast("cpu", dtype=torch.bfloat16):
                        return self._score_fast(part)
                return self._score_fast(part)

        return [scores for part in self._pool.map(run, parts) for scores in part]

    def _autocast(self) -> Any:
        import torch

        if self._bf16:
            return torch.autocast("cpu", dtype=torch.bfloat16)
        return nullcontext()

    @contextmanager
    def _timed(self, phase: str) -> Iterator[None]:
        started = time.perf_counter()
        try:
            yield
        finally:
            self._count(**{f"{phase}_s": time.perf_counter() - started})

    def _count(self, **amounts: float) -> None:
        """Add to the work's figures (workers add at once: under a lock)."""
        with self._work_lock:
            for name, amount in amounts.items():
                setattr(self.work, name, getattr(self.work, name) + amount)

    def _priors(self, batch: Sequence[BackendRequest], items: Sequence[_Item]) -> list[list[float]]:
        """Each answer's log-probability under the same prompt with its content (state and
        goal) replaced by ``N/A``: contextual calibration (Zhao et al., 2021) subtracts it,
        which removes the model's preference for an answer whatever the state (a small
        model's first-listed bias). A prior depends on the question alone, so each is
        computed once and kept."""
        keys: list[tuple[str, str]] = []
        missing: dict[tuple[str, str], _Item] = {}
        for request, item in zip(batch, items, strict=True):
            prompt = request.prompt
            assert prompt is not None
            domain = server_domain(request.domain.name)
            suffix = prompt.suffix.replace(domain.encode(request.request), CONTENT_FREE)
            goal = domain.goal(request.request)
            if goal:
                suffix = suffix.replace(f": {goal}", f": {CONTENT_FREE}", 1)
            key = (prompt.prefix, suffix)
            keys.append(key)
            if key not in self._calibration and key not in missing:
                missing[key] = _Item(
                    prefix=prompt.prefix,
                    suffix_ids=self._tokens(suffix),
                    candidates=item.candidates,
                    candidate_ids=item.candidate_ids,
                )
        if missing:
            for key, prior in zip(missing, self._scores(list(missing.values())), strict=True):
                self._calibration[key] = prior
        return [self._calibration[key] for key in keys]

    def _item(self, request: BackendRequest) -> _Item:
        prompt = request.prompt
        if prompt is None:
            raise ValueError("the transformers backend needs the rendered prompt")
        candidates = list(prompt.allowed_answers)
        return _Item(
            prefix=prompt.prefix,
            suffix_ids=self._tokens(prompt.suffix),
            candidates=candidates,
            candidate_ids=[self._tokens(" " + c) for c in candidates],
        )

    def _tokens(self, text: str) -> list[int]:
        return list(self._tokenizer(text, add_special_tokens=False).input_ids)

    def _answer_of(
        self, request: BackendRequest, item: _Item, scores: list[float]
    ) -> BackendAnswer:
        import torch

        probs = torch.tensor(scores).softmax(0).tolist()
        best = max(range(len(probs)), key=probs.__getitem__)
        candidates = dict(zip(item.candidates, probs, strict=True))
        distribution = action_distribution(request.domain, request.request, candidates)
        text = item.candidates[best]
        if item.reasoning:
            text = f"{item.reasoning}\n{ANSWER_LEAD} {text}"
        return BackendAnswer(text, distribution, candidates=candidates)

    def _reason(self, items: list[_Item]) -> None:
        """A bounded greedy chain of thought for each item, then the answer lead."""
        sequences = [self._prefix_ids(item.prefix) + item.suffix_ids for item in items]
        ids, mask = self._left_pad(sequences)
        out = self._model.generate(
            input_ids=ids,
            attention_mask=mask,
            max_new_tokens=self.cot_max_tokens,
            do_sample=False,
            pad_token_id=self._pad_id,
        )
        for item, new in zip(items, out[:, ids.shape[1] :], strict=True):
            text = self._tokenizer.decode(new, skip_special_tokens=True)
            reasoning = text.split(ANSWER_LEAD)[0].strip()
            item.reasoning = reasoning
            item.suffix_ids = item.suffix_ids + self._tokens(
                f"\n{reasoning}\n{ANSWER_LEAD}" if reasoning else f"\n{ANSWER_LEAD}"
            )

    def _prefix_ids(self, prefix: str) -> list[int]:
        return list(self._tokenizer(prefix, add_special_tokens=True).input_ids)

    def _prefix_cache(self, prefix: str) -> tuple[int, Any]:
        import torch

        key = (self._bf16, prefix)
        cached = self._prefixes.get(key)
        if cached is None:
            ids = torch.tensor([self._prefix_ids(prefix)], device=self._device)
            with self._autocast():
                out = self._model(input_ids=ids, use_cache=True, logits_to_keep=1)
            cached = (ids.shape[1], getattr(out, self._cache_arg))
            self._prefixes[key] = cached
        return cached

    def _left_pad(self, sequences: Sequence[Sequence[int]]) -> tuple[torch.Tensor, torch.Tensor]:
        import torch

        width = max(len(s) for s in sequences)
        ids = torch.full((len(sequences), width), self._pad_id, dtype=torch.long)
        mask = torch.zeros((len(sequences), width), dtype=torch.long)
        for row, seq in enumerate(sequences):
            if seq:
                ids[row, width - len(seq) :] = torch.tensor(seq)
                mask[row, width - len(seq) :] = 1
        return ids.to(self._device), mask.to(self._device)

    def _score(self, prefix: str, items: list[_Item]) -> list[list[float]]:
        """Each candidate's total log-probability, per item.

        One pass runs every prompt's suffix (on the prefix's KV cache) and scores each
        candidate's first token at the last position. Candidates of several tokens then
        continue from their prompt's KV cache, so a prompt is never run twice.
        """
        import torch

        first, cache, mask = self._run_suffixes(prefix, items)
        started = time.perf_counter()
        scores = [
            [float(first[i, c[0]]) for c in item.candidate_ids] for i, item in enumerate(items)
        ]
        longer = [
            (i, j)
            for i, item in enumerate(items)
            for j, tokens in enumerate(item.candidate_ids)
            if len(tokens) > 1
        ]
        for start in range(0, len(longer), self.max_rows):
            chunk = longer[start : start + self.max_rows]
            rows = torch.tensor([i for i, _ in chunk], device=self._device)
            inputs = [items[i].candidate_ids[j][:-1] for i, j in chunk]
            width = max(len(t) for t in inputs)
            ids = torch.full((len(chunk), width), self._pad_id, dtype=torch.long)
            tail = torch.zeros((len(chunk), width), dtype=torch.long)
            for k, tokens in enumerate(inputs):  # right-padded: pads come after, unseen
                ids[k, : len(tokens)] = torch.tensor(tokens)
                tail[k, : len(tokens)] = 1
            row_cache = copy.deepcopy(cache)
            row_cache.batch_select_indices(rows)
            self._count(tokens=ids.numel(), scored=ids.numel())
            row_mask = torch.cat([mask[rows], tail.to(self._device)], dim=1)
            positions = mask[rows].sum(1, keepdim=True) + torch.arange(width, device=self._device)
            logits = self._model(
                input_ids=ids.to(self._device),
                attention_mask=row_mask,
                position_ids=positions,
                use_cache=True,
                **{self._cache_arg: row_cache},
            ).logits
            logprobs = logits.float().log_softmax(-1)
            for k, (i, j) in enumerate(chunk):
                targets = items[i].candidate_ids[j][1:]
                scores[i][j] += float(sum(logprobs[k, t, tok] for t, tok in enumerate(targets)))
        self._count(scoring_s=time.perf_counter() - started)
        return scores

    def _run_suffixes(self, prefix: str, items: list[_Item]) -> tuple[Any, Any, torch.Tensor]:
        """Log-softmax at each prompt's last position, the KV cache, and its attention mask."""
        import torch

        if self.prefix_reuse:
            prefix_len, prefix_cache = self._prefix_cache(prefix)
            ids, suffix_mask = self._left_pad([item.suffix_ids for item in items])
            with self._timed("prefix_copy"):
                cache = copy.deepcopy(prefix_cache)
                cache.batch_repeat_interleave(len(items))
            ones = torch.ones(
                (len(items), prefix_len), dtype=suffix_mask.dtype, device=self._device
            )
            mask = torch.cat([ones, suffix_mask], dim=1)
            positions = prefix_len + (suffix_mask.cumsum(1) - 1).clamp(min=0)
        else:
            prefix_ids = self._prefix_ids(prefix)
            ids, mask = self._left_pad([prefix_ids + item.suffix_ids for item in items])
            cache = None
            positions = (mask.cumsum(1) - 1).clamp(min=0)
        kwargs = {self._cache_arg: cache} if cache is not None else {}
        self._count(tokens=ids.numel(), scored=len(items))
        with self._timed("forward"):
            out = self._model(
                input_ids=ids,
                attention_mask=mask,
                position_ids=positions,
                use_cache=True,
                logits_to_keep=1,
                **kwargs,
            )
            first = out.logits[:, -1].float().log_softmax(-1)
        return first, getattr(out, self._cache_arg), mask

    # The fast path ---------------------------------------------------------------------------

    def _fast_rows(self, prefix: str, items: list[_Item]) -> _Rows | None:
        """Each item's row: its prompt, then each answer's tokens but the last (the inputs
        that predict the next ones), right-padded. None when a row would reach past the
        model's sliding window (the mask below assumes every layer sees the whole row)."""
        prefix_len = len(self._prefix_ids(prefix)) if self.prefix_reuse else 0
        rows: list[list[int]] = []
        groups: list[list[int]] = []
        positions: list[list[int]] = []
        prompt_lens: list[int] = []
        own_prefix = [] if self.prefix_reuse else self._prefix_ids(prefix)
        for item in items:
            prompt = own_prefix + item.suffix_ids
            prompt_lens.append(len(prompt))
            row, group, position = list(prompt), [0] * len(prompt), list(range(len(prompt)))
            for j, tokens in enumerate(item.candidate_ids):
                row += tokens[:-1]
                group += [j + 1] * (len(tokens) - 1)
                position += range(len(prompt), len(prompt) + len(tokens) - 1)
            rows.append(row)
            groups.append(group)
            positions.append([prefix_len + p for p in position])
        deepest = max(max(p) for p in positions) + 1
        if self._window is not None and deepest > self._window:
            return None
        return _Rows(prefix, items, rows, groups, positions, prompt_lens)

    def _score_fast(self, fast: _Rows) -> list[list[float]]:
        """Each candidate's total log-probability, per item, from one pass of the decoder.

        A prompt token sees the prefix and the prompt before it; an answer's token sees the
        prefix, the whole prompt and its own answer's earlier tokens, never another
        answer's. So each logit is the one the exact path computes, up to rounding.
        """
        import torch

        prefix, items, rows, groups, positions, prompt_lens = fast
        width = max(len(r) for r in rows)
        n = len(rows)
        ids = torch.full((n, width), self._pad_id, dtype=torch.long)
        group = torch.full((n, width), -1, dtype=torch.long)
        position = torch.zeros((n, width), dtype=torch.long)
        for k, (row, g, p) in enumerate(zip(rows, groups, positions, strict=True)):
            ids[k, : len(row)] = torch.tensor(row)
            group[k, : len(row)] = torch.tensor(g)
            position[k, : len(row)] = torch.tensor(p)
        index = torch.arange(width)
        causal = index[:, None] >= index[None, :]
        same = (group[:, None, :] == 0) | (group[:, None, :] == group[:, :, None])
        block = causal & same & (group[:, None, :] >= 0)
        block |= torch.eye(width, dtype=torch.bool)  # a pad sees itself: no row without keys
        cache = None
        if self.prefix_reuse:
            prefix_len, prefix_cache = self._prefix_cache(prefix)
            with self._timed("prefix_copy"):
                cache = copy.deepcopy(prefix_cache)
                cache.batch_repeat_interleave(n)
            block = torch.cat([torch.ones((n, width, prefix_len), dtype=torch.bool), block], 2)
        mask = block[:, None].to(self._device)
        if not self._bool_mask:  # eager attention adds its mask
            dtype = self._head.weight.dtype
            mask = torch.zeros(mask.shape, dtype=dtype, device=self._device).masked_fill(
                ~mask, torch.finfo(dtype).min
            )
        kwargs = {self._cache_arg: cache} if cache is not None else {}
        self._count(tokens=ids.numel())
        with self._timed("forward"):
            hidden = self._decoder(
                input_ids=ids.to(self._device),
                attention_mask=mask,
                position_ids=position.to(self._device),
                use_cache=cache is not None,
                **kwargs,
            ).last_hidden_state
        with self._timed("scoring"):
            return self._candidate_scores(items, prompt_lens, hidden)

    def _candidate_scores(
        self, items: list[_Item], prompt_lens: list[int], hidden: torch.Tensor
    ) -> list[list[float]]:
        import torch

        # Which (row, column) scores which token: the prompt's last column scores each
        # answer's first token; an answer's k-th input column scores its (k+1)-th token.
        where: list[tuple[int, int]] = []
        wanted: list[list[list[tuple[int, int]]]] = []  # item, answer -> (position, token)
        for k, item in enumerate(items):
            where.append((k, prompt_lens[k] - 1))
            first = len(where) - 1
            column = prompt_lens[k]
            answers = []
            for tokens in item.candidate_ids:
                pairs = [(first, tokens[0])]
                for token in tokens[1:]:
                    where.append((k, column))
                    pairs.append((len(where) - 1, token))
                    column += 1
                answers.append(pairs)
            wanted.append(answers)
        self._count(scored=len(where))
        at = torch.tensor(where, device=hidden.device)
        picked = hidden[at[:, 0], at[:, 1]].float()
        triples = [(a, p, t) for a, answer in enumerate(_flat(wanted)) for p, t in answer]
        answer_of, position, target_token = (
            torch.tensor(values, device=hidden.device) for values in zip(*triples, strict=True)
        )
        # The target's logit in float32 from the float32 weight (a dot product each); the
        # normaliser from the whole vocabulary's product, in the pass's precision.
        weight = self._head.weight
        target = self._capped((picked[position] * weight[target_token].float()).sum(-1))
        lse = torch.cat(
            [
                self._logsumexp(picked[s : s + SCORE_CHUNK])
                for s in range(0, len(where), SCORE_CHUNK)
            ]
        )
        totals = torch.zeros(int(answer_of.max()) + 1, dtype=torch.float32, device=hidden.device)
        totals.index_add_(0, answer_of, target - lse[position])
        flat = iter(totals.tolist())
        return [[next(flat) for _ in answers] for answers in wanted]

    def _capped(self, logits: torch.Tensor) -> torch.Tensor:
        import torch

        if self._softcap:
            capped: torch.Tensor = torch.tanh(logits / self._softcap) * self._softcap
            return capped
        return logits

    def _logsumexp(self, hidden: torch.Tensor) -> torch.Tensor:
        import torch

        weight = self._head.weight
        if self._bf16:
            if self._head_bf16 is None:
                self._head_bf16 = weight.detach().to(torch.bfloat16)
            weight = self._head_bf16
            hidden = hidden.to(torch.bfloat16)
        logits: torch.Tensor = torch.nn.functional.linear(hidden, weight).float()
        return self._capped(logits).logsumexp(-1)
