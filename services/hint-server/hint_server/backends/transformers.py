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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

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
    ) -> None:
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
        self.model_id = resolve(model).model_id
        self.adapter_name = adapter_id(adapter) if adapter is not None else None
        if self.adapter_name is not None:
            self.model_id += f"+{self.adapter_name}"
        self._ready = False
        self._lock = threading.Lock()  # one forward pass at a time, whatever the batcher does
        self._prefixes: LRUCache[str, tuple[int, Any]] = LRUCache(maxsize=32)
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
        )

    @classmethod
    def from_loaded(
        cls, model: Any, tokenizer: Any, *, model_id: str, cot_max_tokens: int = 64
    ) -> TransformersBackend:
        """A backend over a model already in memory (``hint-tune`` scores its held-out split
        with the model it is training, exactly as the server would)."""
        backend = cls(cache_dir=Path(), cot_max_tokens=cot_max_tokens)
        backend.model_id = model_id
        backend._attach(model, tokenizer)
        backend._ready = True
        return backend

    def forget_prefixes(self) -> None:
        """Drop the prefixes' KV caches: needed after the weights changed."""
        self._prefixes.clear()
        self._calibration.clear()

    @property
    def decoding(self) -> Mapping[str, Any]:
        # How answers are chosen; prefix reuse is left out: it changes speed, not answers.
        decoding: dict[str, Any] = {"method": "score", "cot_max_tokens": self.cot_max_tokens}
        if self.calibrate:  # only when on, so that the keys of uncalibrated hints stay
            decoding["calibrate"] = "contextual"
        return decoding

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
        self._model = model
        self._tokenizer = tokenizer
        self._device = next(model.parameters()).device
        self._pad_id = tokenizer.pad_token_id or tokenizer.eos_token_id or 0
        # transformers 5.x renamed past_key_values to cache (the old name warns, then goes).
        base = model.get_base_model() if hasattr(model, "get_base_model") else model
        forward = inspect.signature(base.forward).parameters
        self._cache_arg = "cache" if "cache" in forward else "past_key_values"

    # Answering -------------------------------------------------------------------------------

    def answer(self, batch: Sequence[BackendRequest]) -> list[BackendAnswer]:
        import torch

        with self._lock, torch.inference_mode():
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
            for i, item_scores in zip(
                members, self._score(prefix, [items[i] for i in members]), strict=True
            ):
                scores[i] = item_scores
        return scores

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

        cached = self._prefixes.get(prefix)
        if cached is None:
            ids = torch.tensor([self._prefix_ids(prefix)], device=self._device)
            out = self._model(input_ids=ids, use_cache=True, logits_to_keep=1)
            cached = (ids.shape[1], getattr(out, self._cache_arg))
            self._prefixes[prefix] = cached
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
        return scores

    def _run_suffixes(self, prefix: str, items: list[_Item]) -> tuple[Any, Any, torch.Tensor]:
        """Log-softmax at each prompt's last position, the KV cache, and its attention mask."""
        import torch

        if self.prefix_reuse:
            prefix_len, prefix_cache = self._prefix_cache(prefix)
            ids, suffix_mask = self._left_pad([item.suffix_ids for item in items])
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
        out = self._model(
            input_ids=ids,
            attention_mask=mask,
            position_ids=positions,
            use_cache=True,
            logits_to_keep=1,
            **kwargs,
        )
        return out.logits[:, -1].float().log_softmax(-1), getattr(out, self._cache_arg), mask
