"""Prometheus metrics, on a registry of their own so that each app (and test) counts apart."""

from __future__ import annotations

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram, disable_created_metrics

# *_created series double what a scrape carries and no dashboard here reads them.
disable_created_metrics()  # type: ignore[no-untyped-call]

_LATENCY_BUCKETS = (0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10)
_BATCH_BUCKETS = (1, 2, 4, 8, 16, 32, 64, 128, 256)


OTHER_CLIENTS = "other"


class ClientLabels:
    """The label a client id gets: its own for the first ``max_clients`` ids seen, else
    ``other``, so that a stream of made-up ids cannot grow the metrics without bound."""

    def __init__(self, max_clients: int) -> None:
        self.max_clients = max_clients
        self._known: set[str] = set()

    def __call__(self, client: str) -> str:
        if client in self._known:
            return client
        if len(self._known) < self.max_clients:
            self._known.add(client)
            return client
        return OTHER_CLIENTS


class Metrics:
    def __init__(
        self, registry: CollectorRegistry | None = None, *, max_client_labels: int = 64
    ) -> None:
        self.registry = registry or CollectorRegistry()
        self.client_label = ClientLabels(max_client_labels)
        r = self.registry
        self.requests = Counter(
            "hintrl_http_requests",
            "HTTP requests by route and status.",
            ["route", "status"],
            registry=r,
        )
        self.request_latency = Histogram(
            "hintrl_http_request_duration_seconds",
            "HTTP request latency by route.",
            ["route"],
            buckets=_LATENCY_BUCKETS,
            registry=r,
        )
        self.hints = Counter("hintrl_hints", "Hints answered, by source.", ["source"], registry=r)
        self.fallbacks = Counter(
            "hintrl_fallbacks", "Neutral hints answered, by reason.", ["reason"], registry=r
        )
        self.gated = Counter(
            "hintrl_gated",
            "Hints made neutral (reason unsure) by the confidence gate, by the source they "
            "came from (model, cache, student).",
            ["source"],
            registry=r,
        )
        self.cache = Counter(
            "hintrl_cache_lookups",
            "Cache look-ups of distinct keys: hit or miss.",
            ["result"],
            registry=r,
        )
        self.cache_errors = Counter(
            "hintrl_cache_errors", "Cache operations that failed and were bypassed.", registry=r
        )
        self.cache_bypassed = Counter(
            "hintrl_cache_bypassed",
            "Keys looked up while Redis was unreachable (misses).",
            registry=r,
        )
        self.singleflight = Counter(
            "hintrl_singleflight_shared",
            "Misses that joined a computation already in flight.",
            registry=r,
        )
        self.batch_size = Histogram(
            "hintrl_backend_batch_size",
            "Prompts per backend call.",
            buckets=_BATCH_BUCKETS,
            registry=r,
        )
        self.backend_latency = Histogram(
            "hintrl_backend_duration_seconds",
            "Duration of one backend call.",
            buckets=_LATENCY_BUCKETS,
            registry=r,
        )
        self.backend_errors = Counter(
            "hintrl_backend_errors", "Backend calls that raised.", registry=r
        )
        self.render_errors = Counter(
            "hintrl_render_errors",
            "Valid requests whose prompt could not be rendered (a server bug; each answered "
            "backend_error).",
            registry=r,
        )
        self.invalid_outputs = Counter(
            "hintrl_invalid_outputs",
            "Backend answers that were not an allowed action.",
            registry=r,
        )
        self.queue_depth = Gauge(
            "hintrl_queue_depth", "Prompts waiting for or inside a backend call.", registry=r
        )
        self.shed = Counter(
            "hintrl_shed_requests",
            "Requests whose misses the full queue refused (a 503, or overloaded hints).",
            registry=r,
        )
        self.client_hints = Counter(
            "hintrl_client_hints",
            "Hints answered, by client (the X-Client-Id header) and source.",
            ["client", "source"],
            registry=r,
        )
        self.client_tokens = Counter(
            "hintrl_client_tokens",
            "Model tokens spent, by client and kind (prompt, completion).",
            ["client", "kind"],
            registry=r,
        )
        self.client_model_seconds = Counter(
            "hintrl_client_model_seconds",
            "Model time spent, by client (each prompt's share of its batch).",
            ["client"],
            registry=r,
        )
        self.client_shed = Counter(
            "hintrl_client_shed_requests",
            "Requests whose misses were refused, by client: the queue or its share was full.",
            ["client"],
            registry=r,
        )
        # The student hinter and its teacher (issue 28)
        self.student_labels = Counter(
            "hintrl_student_labels",
            "Model answers the student trained on.",
            registry=r,
        )
        self.student_agreed = Counter(
            "hintrl_student_agreed",
            "Labels the student predicted right before training on them (student = teacher "
            "is agreed / labels).",
            registry=r,
        )
        self.student_recent_agreement = Gauge(
            "hintrl_student_recent_agreement",
            "Student = teacher over its last 500 labels, by student id.",
            ["student"],
            registry=r,
        )
        self.teacher_calls = Counter(
            "hintrl_teacher_calls",
            "Model calls sent in the background to teach the student.",
            registry=r,
        )
        self.teacher_queue = Gauge(
            "hintrl_teacher_queue", "States waiting for the teacher's model call.", registry=r
        )
        self.prompt_cache = Counter(
            "hintrl_prompt_cache_lookups",
            "Prompts looked up at the prompt level: hit (another state's call of the same "
            "prompt answered it) or miss (the backend computed it).",
            ["result"],
            registry=r,
        )
        self.model_prompts = Counter(
            "hintrl_model_prompts", "Prompts the backend computed.", registry=r
        )
