"""The student hinter: a small network that learns the model's answers and answers misses at
once (issue 28; ONI's idea, for action hints).

One student per (domain, prompt options, model id, templates, decoding, feature size): the
same key parameters as the cache (``HintService.key_params``), so a changed model or
template starts a new student, as it starts new cache entries. Its input is the domain's
``student_features`` of the validated request; its labels are the model's valid answers,
the very proposals the cache holds. Before a label trains the student, the student's own
prediction for that state is compared with it: that running agreement ("student = teacher")
is measured on states the student has not been trained on, so it is not a training score.

The server trains off its event loop (``train_round`` in a thread) on a second copy of the
network, and ``publish`` copies the trained weights into the one that answers: an answer
never waits for training and never reads a half-updated network. ``learn`` does all three
at once, for a caller without a loop (hint-eval, tests).

torch is imported here alone, and only when a student is asked for (``HINT_STUDENT``).
"""

from __future__ import annotations

import copy
import hashlib
import logging
import os
import tempfile
import threading
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hint_server.gate import sure
from hintrl_schemas import DomainSpec
from hintrl_schemas.base import HintRequestBase
from hintrl_schemas.cache_key import canonical_json

if TYPE_CHECKING:
    import numpy as np

log = logging.getLogger(__name__)

RECENT = 500
"""Labels over which ``recent_agreement`` is counted."""


@dataclass(frozen=True)
class StudentConfig:
    min_confidence: float
    """The student answers a miss only when its top action has at least this probability."""
    hidden: int = 128
    lr: float = 1e-3
    batch_size: int = 64
    steps_per_label_batch: int = 4
    buffer: int = 20_000
    """Labels kept to train on (the oldest go first): about 90 MB of Minigrid features."""
    min_labels: int = 32
    """The student stays silent until it has trained on this many labels."""
    save_dir: Path | None = None
    save_every: int = 1_000
    """Labels between two saves (and one at shutdown), when ``save_dir`` is set: a save
    writes the labels kept too (tens of MB when the buffer is full)."""


@dataclass(frozen=True)
class StudentAnswer:
    action: int
    action_name: str
    distribution: dict[str, float]
    confidence: float


def student_id(domain: str, options: dict[str, Any], key_params: dict[str, Any], size: int) -> str:
    """The student's identity: what its labels depend on and what its network reads."""
    identity = {"domain": domain, "options": options, "key": key_params["id"], "features": size}
    return hashlib.blake2b(canonical_json(identity), digest_size=8).hexdigest()


class Student:
    """One student network with its labels, its optimiser and its agreement counts."""

    def __init__(self, sid: str, spec: DomainSpec, size: int, config: StudentConfig) -> None:
        import numpy as np
        import torch
        from torch import nn

        self.id = sid
        self.spec = spec
        self.size = size
        self.config = config
        self._np = np
        self._torch = torch
        self.net = nn.Sequential(
            nn.Linear(size, config.hidden),
            nn.ReLU(),
            nn.Linear(config.hidden, config.hidden),
            nn.ReLU(),
            nn.Linear(config.hidden, len(spec.actions)),
        )
        self._learner = copy.deepcopy(self.net)
        self.optimizer = torch.optim.Adam(self._learner.parameters(), lr=config.lr)
        self._features: deque[np.ndarray] = deque(maxlen=config.buffer)
        self._labels: deque[int] = deque(maxlen=config.buffer)
        self._recent: deque[bool] = deque(maxlen=RECENT)
        self._rng = np.random.default_rng(0)
        # The labels grow on the event loop while a training thread samples and saves them.
        self._buffer_lock = threading.Lock()
        # Held through a training round and a save: a save at shutdown must not read the
        # optimiser while a round still running in its thread steps it.
        self._round_lock = threading.RLock()
        self.labels = 0
        self.agreed = 0
        self.answers = 0
        self.unsure = 0
        self._unsaved = 0

    # Counts ---------------------------------------------------------------------------

    @property
    def agreement(self) -> float | None:
        return self.agreed / self.labels if self.labels else None

    @property
    def recent_agreement(self) -> float | None:
        return sum(self._recent) / len(self._recent) if self._recent else None

    def describe(self) -> dict[str, Any]:
        agreement, recent = self.agreement, self.recent_agreement
        return {
            "id": self.id,
            "domain": self.spec.name,
            "labels": self.labels,
            "agreement": None if agreement is None else round(agreement, 4),
            "recent_agreement": None if recent is None else round(recent, 4),
            "answers": self.answers,
            "unsure": self.unsure,
        }

    # Answering ------------------------------------------------------------------------

    def _probabilities(
        self, features: Sequence[np.ndarray], masks: Sequence[Sequence[bool] | None]
    ) -> np.ndarray:
        torch = self._torch
        with torch.no_grad():
            logits = self.net(torch.from_numpy(self._np.stack(features)))
            for row, mask in enumerate(masks):
                if mask is not None:
                    allowed = torch.as_tensor(mask, dtype=torch.bool)
                    logits[row] = logits[row].masked_fill(~allowed, float("-inf"))
            probabilities: np.ndarray = torch.softmax(logits, dim=-1).numpy()
        return probabilities

    def answer(
        self, features: Sequence[np.ndarray], masks: Sequence[Sequence[bool] | None]
    ) -> list[StudentAnswer | None]:
        """An answer per state, or None where the student is not confident enough (or has
        not learnt enough yet)."""
        if self.labels < self.config.min_labels:
            self.unsure += len(features)
            return [None] * len(features)
        answers: list[StudentAnswer | None] = []
        for row in self._probabilities(features, masks):
            best = int(row.argmax())
            confidence = float(row[best])
            if not sure(confidence, self.config.min_confidence):
                self.unsure += 1
                answers.append(None)
                continue
            self.answers += 1
            distribution = {
                name: round(float(p), 4)
                for name, p in zip(self.spec.actions, row, strict=True)
                if p > 0
            }
            answers.append(StudentAnswer(best, self.spec.actions[best], distribution, confidence))
        return answers

    # Learning -------------------------------------------------------------------------

    def observe(
        self,
        features: Sequence[np.ndarray],
        masks: Sequence[Sequence[bool] | None],
        actions: Sequence[int],
    ) -> int:
        """Count the answering network's agreement with each new label, then keep the
        labels to train on; the number agreed."""
        predicted = self._probabilities(features, masks).argmax(axis=1)
        hits = [int(guess) == action for guess, action in zip(predicted, actions, strict=True)]
        with self._buffer_lock:
            self._recent.extend(hits)
            self.labels += len(actions)
            self.agreed += sum(hits)
            self._features.extend(features)
            self._labels.extend(actions)
            self._unsaved += len(actions)
        return sum(hits)

    def train_round(self) -> None:
        """A few minibatch steps of the learning copy on the labels kept (safe in a thread
        while the answering copy answers); saved every ``save_every`` labels."""
        with self._round_lock:
            self._train_round()

    def _train_round(self) -> None:
        torch, np = self._torch, self._np
        loss_fn = torch.nn.functional.cross_entropy
        for _ in range(self.config.steps_per_label_batch):
            with self._buffer_lock:
                n = len(self._labels)
                if not n:
                    return
                rows = self._rng.integers(0, n, size=min(self.config.batch_size, n))
                x = torch.from_numpy(np.stack([self._features[i] for i in rows]))
                y = torch.as_tensor([self._labels[i] for i in rows])
            loss = loss_fn(self._learner(x), y)
            self.optimizer.zero_grad()
            loss.backward()
            self.optimizer.step()
        if self.config.save_dir is not None and self._unsaved >= self.config.save_every:
            self.save()

    def publish(self) -> None:
        """The trained weights into the answering network (in the thread that answers)."""
        self.net.load_state_dict(self._learner.state_dict())

    def learn(
        self,
        features: Sequence[np.ndarray],
        masks: Sequence[Sequence[bool] | None],
        actions: Sequence[int],
    ) -> int:
        """``observe``, ``train_round`` and ``publish`` at once; the number agreed."""
        agreed = self.observe(features, masks, actions)
        self.train_round()
        self.publish()
        return agreed

    # Persistence ----------------------------------------------------------------------

    def path(self) -> Path | None:
        return None if self.config.save_dir is None else self.config.save_dir / f"{self.id}.pt"

    def save(self) -> None:
        """Write the learning network, optimiser, labels and counts atomically (a reader sees
        the old file or the new one, never half of one); a training round under way in
        another thread finishes first."""
        path = self.path()
        if path is None:
            return
        with self._round_lock:  # the tensors are written as they are: no step meanwhile
            with self._buffer_lock:
                state = {
                    "id": self.id,
                    "net": self._learner.state_dict(),
                    "optimizer": self.optimizer.state_dict(),
                    "features": self._np.stack(self._features) if self._features else None,
                    "labels": list(self._labels),
                    "recent": list(self._recent),
                    "counts": [self.labels, self.agreed, self.answers, self.unsure],
                }
                self._unsaved = 0
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
            try:
                with os.fdopen(fd, "wb") as f:
                    self._torch.save(state, f)
                    f.flush()
                    os.fsync(f.fileno())
                os.replace(tmp, path)
            except BaseException:
                Path(tmp).unlink(missing_ok=True)
                raise

    def load(self) -> bool:
        """Take up a saved student of the same id; False when there is none (or it cannot
        be read, which is logged: the student starts afresh rather than the server failing)."""
        path = self.path()
        if path is None or not path.exists():
            return False
        try:
            state = self._torch.load(path, weights_only=False)
            if state["id"] != self.id:
                raise ValueError(f"{path} holds student {state['id']}, not {self.id}")
            self._learner.load_state_dict(state["net"])
            self.net.load_state_dict(state["net"])
            self.optimizer.load_state_dict(state["optimizer"])
        except Exception:
            log.exception(
                "a saved student could not be read; starting afresh", extra={"path": str(path)}
            )
            return False
        if state["features"] is not None:
            self._features.extend(state["features"])
        self._labels.extend(state["labels"])
        self._recent.extend(state["recent"])
        self.labels, self.agreed, self.answers, self.unsure = state["counts"]
        return True


class Students:
    """Every student of a server, made on first use (and taken up from ``save_dir``)."""

    def __init__(self, config: StudentConfig) -> None:
        self.config = config
        self._students: dict[str, Student] = {}
        # Options models are frozen, so hashable: a lookup on the per-request path costs no
        # JSON dump and no digest once the student exists.
        self._known: dict[tuple[str, Any, str, int], Student] = {}

    def for_request(
        self, spec: DomainSpec, request: HintRequestBase, key_params: dict[str, Any], size: int
    ) -> Student:
        known = (spec.name, request.options, key_params["id"], size)
        if (student := self._known.get(known)) is not None:
            return student
        options = request.options.model_dump(mode="json")
        sid = student_id(spec.name, options, key_params, size)
        student = self._students.get(sid)
        if student is None:
            student = Student(sid, spec, size, self.config)
            if student.load():
                log.info("student taken up", extra={"student": sid, "labels": student.labels})
            self._students[sid] = student
        self._known[known] = student
        return student

    def all(self) -> list[Student]:
        return list(self._students.values())

    def save(self) -> None:
        for student in self._students.values():
            try:
                student.save()
            except OSError:
                log.exception("student save failed", extra={"student": student.id})
