"""``rl-trainer train --save-states N``: the states a run visits, saved as the wire requests
its hints would be asked with, with the oracle's action, spread over the run's frames; and
training the same with or without them."""

from __future__ import annotations

import functools
import json
from collections import Counter
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hintrl_schemas import Hint, UnavailableReason
from hintrl_schemas.domains.minigrid import ACTIONS
from rl_trainer.core.hint_sources import ServerHints
from rl_trainer.core.saved_states import (
    STAGES,
    STATES_FILE,
    SavedState,
    StateReservoirs,
    read_states,
    stage_of,
)
from rl_trainer.running import checkpoints
from rl_trainer.running.parts import hinted, make_vec_env, schedule_for, state_sample
from rl_trainer.running.run import run_one, write_states
from rl_trainer.running.settings import default_settings, run_config
from rl_trainer.train import TrainArgs


class RecordingClient:
    """A hint client that records the wire requests it would send and answers none."""

    near = None

    def __init__(self) -> None:
        self.sent: list[dict[str, Any]] = []

    def resting(self) -> bool:
        return False

    def hints(self, requests: Sequence[dict[str, Any]]) -> list[Hint]:
        self.sent.extend(requests)
        return [Hint.neutral(UnavailableReason.timeout)] * len(requests)


def canonical(request: dict[str, Any]) -> str:
    return json.dumps(request, sort_keys=True)


def test_saved_states_round_trip_to_the_requests_the_hints_were_asked_with(
    tmp_path: Path,
) -> None:
    args = TrainArgs(env="BabyAI-GoToObj-v0", hints="llm", n_envs=3, history=3, frames=90)
    args = replace(args, save_states=1_000, encoding="relative")  # room for every state
    venv = make_vec_env(args, 0, oracle=True, oracle_sample=1.0)
    sampler = state_sample(args, venv, 0)
    assert sampler is not None
    client = RecordingClient()
    provider = ServerHints(client, options={"encoding": "relative"}, deadline_ms=None)  # type: ignore[arg-type]
    env = hinted(args, sampler, provider, schedule_for(args, 0))
    rng = np.random.default_rng(0)
    env.reset()
    for _ in range(30):
        env.step(rng.integers(len(ACTIONS), size=3))
    env.close()
    saved = sampler.states()
    # Every state the hints were asked for, and no other, once each: the same requests.
    assert Counter(canonical(s.request) for s in saved) == Counter(map(canonical, client.sent))
    assert len(saved) == 3 * 31
    assert {s.request["options"]["encoding"] for s in saved} == {"relative"}
    assert any(len(s.request["history"]) == 3 for s in saved)
    assert all(s.oracle is None or s.oracle in ACTIONS for s in saved)
    assert [s.frame for s in saved] == sorted(s.frame for s in saved)
    assert saved[-1].frame == 90
    # Through the file and back: the same states, the same requests.
    path = tmp_path / STATES_FILE
    write_states(path, saved)
    assert read_states([path]) == saved
    assert read_states([tmp_path]) == saved  # a run's folder names its file
    first = json.loads(path.read_text().splitlines()[0])
    assert first["stage"] == "early"


def test_the_sample_is_spread_over_the_thirds_of_the_run() -> None:
    frames = 3_000
    reservoirs = StateReservoirs(30, frames, seed=0)
    for frame in range(frames):
        reservoirs.offer(frame, functools.partial(state, frame, frames))
    kept = reservoirs.states()
    assert len(kept) == 30
    by_stage = Counter(s.stage for s in kept)
    assert by_stage == dict.fromkeys(STAGES, 10)
    for third, stage in enumerate(STAGES):
        frames_kept = [s.frame for s in kept if s.stage == stage]
        # Drawn from the whole third, not its first states.
        start = third * 1000
        assert min(frames_kept) < start + 300
        assert max(frames_kept) > start + 700
    assert reservoirs.seen == (1000, 1000, 1000)


def test_a_resumed_sample_draws_on_as_if_never_stopped() -> None:
    whole = StateReservoirs(9, 300, seed=1)
    first = StateReservoirs(9, 300, seed=1)
    for frame in range(300):
        whole.offer(frame, functools.partial(state, frame, 300))
        if frame < 150:
            first.offer(frame, functools.partial(state, frame, 300))
    resumed = StateReservoirs(9, 300, seed=1)
    resumed.load_state_dict(json.loads(json.dumps(first.state_dict())))
    for frame in range(150, 300):
        resumed.offer(frame, functools.partial(state, frame, 300))
    assert resumed.states() == whole.states()


def state(frame: int, frames: int) -> SavedState:
    request = {"domain": "minigrid", "state": {"frame": frame}, "history": [], "goal": ""}
    return SavedState("env", 0, frame, frames, "forward", request)


def test_stages_are_thirds_of_the_budget() -> None:
    assert [stage_of(f, 30) for f in (0, 9, 10, 19, 20, 29, 31)] == [
        "early",
        "early",
        "middle",
        "middle",
        "late",
        "late",
        "late",
    ]


@pytest.mark.usefixtures("one_torch_thread")
def test_a_baseline_trains_the_same_with_its_states_saved(tmp_path: Path) -> None:
    base = TrainArgs(
        env="BabyAI-GoToObj-v0",
        frames=512,
        n_envs=2,
        ppo_steps=64,
        eval_episodes=0,
        hint_quality_sample=0.5,
        progress=False,
        plot=False,
    )
    plain = run_one(replace(base, out=tmp_path / "plain"), 0, None)
    saving = run_one(replace(base, out=tmp_path / "saving", save_states=20), 0, None)
    episodes = (plain.run_dir / "episodes.csv").read_text()
    assert episodes == (saving.run_dir / "episodes.csv").read_text()
    assert not (plain.run_dir / STATES_FILE).exists()
    states = read_states([saving.run_dir])
    assert len(states) == saving.summary["saved_states"]["saved"] > 0
    assert all(s.env == "BabyAI-GoToObj-v0" and s.frames == 512 for s in states)
    # The same run for --resume and a sweep: a summary from before the flag still counts.
    config = run_config(replace(base, save_states=200), 0)
    older = {k: v for k, v in config.items() if k != "save_states"}
    assert checkpoints.differences(older, config, default_settings()) == []
