"""All of the server's configuration, read once from ``HINT_*`` variables or the CLI."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Literal

from pydantic import Field, SecretStr
from pydantic_settings import BaseSettings, SettingsConfigDict


class BackendName(StrEnum):
    mock = "mock"
    transformers = "transformers"
    openai = "openai"
    vllm = "vllm"


class OpenAIMode(StrEnum):
    completions = "completions"
    chat = "chat"


class AnswerConstraint(StrEnum):
    none = "none"
    choice = "choice"
    grammar = "grammar"


class Settings(BaseSettings):
    """The server's settings.

    Every field is also a CLI flag (``--max-batch-size``) and a variable
    (``HINT_MAX_BATCH_SIZE``); flags win over variables, variables over defaults.
    """

    model_config = SettingsConfigDict(
        env_prefix="HINT_",
        env_file=None,
        extra="ignore",
        cli_kebab_case=True,
        cli_prog_name="hint-server",
        cli_implicit_flags=True,
    )

    # Serving
    host: str = Field(default="127.0.0.1", description="Bind address; 0.0.0.0 only on purpose.")
    port: int = Field(default=8000, ge=0, le=65535)
    workers: int = Field(default=1, ge=1, description="uvicorn worker processes.")
    log_level: str = Field(default="info")
    access_log: bool = Field(
        default=False, description="One log line per request (off: it costs more than a hit)."
    )
    drain_timeout_s: int = Field(
        default=10, gt=0, description="On SIGTERM, how long in-flight requests may finish."
    )
    ui_enabled: bool = Field(
        default=True,
        description="Serve the prompt lab at /ui. Its page is static and open; what it shows "
        "comes from routes that need the API key like every other.",
    )

    # Security and limits
    api_key: SecretStr | None = Field(
        default=None, description="When set, every route but /healthz needs 'Bearer <key>'."
    )
    metrics_public: bool = Field(default=False, description="Serve /metrics without the key.")
    max_body_bytes: int = Field(default=4 * 1024 * 1024, gt=0)

    # Backend
    backend: BackendName = Field(
        default=BackendName.transformers,
        description="transformers (in-process; the embedded Gemma 3 270M unless --model), "
        "openai (any OpenAI-compatible server), vllm (in-process, GPU) or mock (rules).",
    )
    model: str | None = Field(
        default=None,
        description="transformers/vllm: a local Hugging Face folder or GGUF file; unset means "
        "the embedded Gemma 3 270M. openai: the served model's name.",
    )
    adapter: Path | None = Field(
        default=None,
        description="transformers: a LoRA adapter folder (hint-tune train's output), merged "
        "into the model at load; its hash joins the model id and so the cache key.",
    )
    calibrate: bool = Field(
        default=False,
        description="transformers: contextual calibration; each answer's score less its "
        "score when the state and goal read N/A (counters a bias toward one answer).",
    )
    model_cache_dir: Path = Field(
        default=Path("~/.cache/hintrl/models").expanduser(),
        description="Where a GGUF is converted once, so that later starts load fast.",
    )
    torch_dtype: str = Field(default="auto", description="auto: float32 on CPU, bfloat16 on GPU.")
    torch_device: str = Field(default="auto", description="auto: cuda when there is one.")
    torch_threads: int | None = Field(default=None, ge=1, description="CPU threads for torch.")
    prefix_reuse: bool = Field(
        default=True, description="Compute the static prompt prefix's KV cache once and reuse it."
    )
    cot_max_tokens: int = Field(
        default=64, ge=1, le=1024, description="Chain of thought: reasoning tokens at most."
    )
    embedded_fast: bool = Field(
        default=True,
        description="transformers: the fast path; every allowed answer scored in the "
        "prompt's own forward pass, its products in --embedded-precision. Off: the exact "
        "path (float32, answers of several tokens in a second pass).",
    )
    embedded_precision: Literal["auto", "float32", "bfloat16"] = Field(
        default="auto",
        description="transformers, fast path: the matrix products' type; auto is bfloat16 "
        "on a CPU with native bfloat16 (AVX512-BF16, AMX) and a float32 model, float32 "
        "elsewhere. Norms, softmax and the residual stream stay float32.",
    )
    embedded_workers: int | None = Field(
        default=None,
        ge=1,
        description="transformers, fast path on a CPU: the batch split over this many "
        "threads, each one torch thread (independent workers keep pace on cores that other "
        "processes share, where one multi-threaded product waits for its slowest thread). "
        "Default: --torch-threads, else torch's own thread count.",
    )
    openai_base_url: str = Field(
        default="http://127.0.0.1:8080/v1", description="openai: the server's /v1 URL."
    )
    openai_api_key: SecretStr | None = Field(default=None, description="openai: bearer token.")
    openai_mode: OpenAIMode = Field(default=OpenAIMode.completions)
    openai_constraint: AnswerConstraint = Field(
        default=AnswerConstraint.none,
        description="openai: constrain the answer to the allowed ones: choice (vLLM's "
        "structured outputs) or grammar (llama.cpp's GBNF).",
    )
    openai_timeout_s: float = Field(default=10.0, gt=0, description="openai: per request.")
    openai_retries: int = Field(default=2, ge=0, description="openai: retries with backoff.")
    openai_max_connections: int = Field(default=32, ge=1)
    openai_max_in_flight: int | None = Field(
        default=None,
        ge=1,
        description="openai: most completions in flight at once (the server's slots: 1 for "
        "llama.cpp's default); the others wait their turn, their timeout not yet running. "
        "Per worker process: with --workers N, N times this reach the server. "
        "Default: openai_max_connections.",
    )
    openai_breaker_failures: int = Field(
        default=5, ge=1, description="openai: consecutive failures that open the breaker."
    )
    openai_breaker_reset_s: float = Field(
        default=10.0, gt=0, description="openai: how long the breaker stays open."
    )
    vllm_gpu_memory_utilization: float = Field(default=0.5, gt=0, le=1)
    vllm_max_model_len: int = Field(default=4096, ge=256)
    mock_latency_ms: float = Field(default=0.0, ge=0, description="Mock: delay per batch call.")
    mock_failure_rate: float = Field(
        default=0.0, ge=0, le=1, description="Mock: share of batch calls that raise."
    )
    mock_malformed_rate: float = Field(
        default=0.0, ge=0, le=1, description="Mock: share of answers that are not an action."
    )
    mock_seed: int = Field(default=0, description="Mock: seed of its failure draws.")

    # The hint log
    log_path: Path | None = Field(
        default=None,
        description="The hint log: every model answer with its request, appended here as "
        "JSON lines (the debugging record and hint-tune's distillation set); unset: no log. "
        "No secret is written: no headers, no keys, no client ids.",
    )
    log_max_bytes: int = Field(
        default=64 * 1024 * 1024, ge=1024, description="The hint log rotates past this size."
    )
    log_backups: int = Field(
        default=3, ge=0, description="Rotated hint log files kept (file.1, file.2, ...)."
    )

    # Batching and deadlines
    max_batch_size: int = Field(default=32, ge=1, description="Prompts per backend call.")
    max_wait_ms: float = Field(
        default=5.0, ge=0, description="How long a batch waits to fill after its first prompt."
    )
    max_concurrent_batches: int = Field(default=1, ge=1, description="Backend calls at once.")
    max_queue: int = Field(
        default=4096, ge=1, description="Prompts waiting or running; beyond it the server sheds."
    )
    max_queue_per_client: int = Field(
        default=1024,
        ge=1,
        description="Prompts one client (X-Client-Id) may have queued; beyond it that client "
        "alone is shed, so one trainer's flood leaves room for the others.",
    )
    max_client_labels: int = Field(
        default=64, ge=1, description="Client ids with their own metrics label; later: other."
    )
    default_deadline_ms: int = Field(default=1000, ge=1, le=60_000)

    # Cache
    cache_url: str | None = Field(
        default=None, description="redis://host:port/db; unset means an in-process LRU."
    )
    cache_max_entries: int = Field(default=100_000, ge=1, description="In-process LRU size.")
    cache_ttl_s: float = Field(default=24 * 3600.0, gt=0)
    cache_ttl_jitter: float = Field(
        default=0.1, ge=0, lt=1, description="Each entry lives ttl * (1 - U(0, jitter))."
    )
    cache_timeout_s: float = Field(default=0.25, gt=0, description="Per Redis operation.")
    cache_retry_s: float = Field(
        default=1.0, gt=0, description="After a Redis failure, bypass it this long, then probe."
    )

    # The confidence gate
    min_confidence: float = Field(
        default=0.0,
        ge=0,
        le=1,
        description="A hint whose confidence (a scoring backend's probability of its "
        "answer) is below this is neutral, reason unsure, and counted (hintrl_gated); one "
        "without a confidence passes only at 0. The gate reads the cached answer, so the "
        "cache keeps it for any threshold. A call may send its own (X-Min-Confidence). "
        "0: every hint.",
    )

    # Prompt-level sharing and the student hinter (issue 28)
    prompt_sharing: bool = Field(
        default=True,
        description="States whose prompts are identical (the same rendered text, allowed "
        "answers, model and decoding) share one model call, and a second cache level keyed "
        "on the prompt answers later ones.",
    )
    student: bool = Field(
        default=False,
        description="A small network per domain, prompt options and model, trained online on "
        "the model's answers, answers every cache miss at once (source student; below "
        "--student-min-confidence the hint is neutral, reason unsure); the model answers "
        "them in the background, newest first, and its answers fill the cache and train the "
        "student. Needs torch (the llm extra).",
    )
    student_min_confidence: float = Field(
        default=0.6, ge=0, le=1, description="The student answers above this probability."
    )
    student_dir: Path | None = Field(
        default=None,
        description="Where students are saved (every 1,000 labels and at shutdown) and taken up "
        "at start; one file per student id, so a changed model or template starts anew.",
    )
    student_queue: int = Field(
        default=4096, ge=1, description="States waiting for the teacher at most (oldest dropped)."
    )
    student_teacher_rate: float | None = Field(
        default=None, gt=0, description="Teacher model calls per second at most; unset: no cap."
    )
    student_teacher_share: float | None = Field(
        default=None,
        gt=0,
        description="Teacher model calls per 1,000 hints answered at most; unset: no cap.",
    )
