"""hint-tune collect and the tuning set: teachers, ε-greedy coverage, splits, answers."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hint_server.hint_log import HintLog
from hint_tune.collect import CollectArgs, collect, from_logs
from hint_tune.data import Example, read_examples, split_by_seed
from hint_tune.train import TuneArgs, answer_for, request_with_options
from rl_trainer.core.saved_states import STATES_FILE, SavedState, states_jsonl
from tests.helpers import distinct_requests, minigrid_request

GOTO = ("BabyAI-GoToObj-v0",)


def test_oracle_examples_are_the_bots_actions_on_its_own_and_eps_greedy_states(
    tmp_path: Path,
) -> None:
    args = CollectArgs(out=tmp_path / "d.jsonl", envs=GOTO, seeds=(3, 4), epsilons=(0.0, 0.5))
    path, n = collect(args)
    examples = list(read_examples([path]))
    assert len(examples) == n > 0
    assert {e.behaviour for e in examples} == {"teacher", "eps=0.5"}
    assert {e.seed for e in examples} == {3, 4}
    first = examples[0]
    # The first state of seed 3 is the env's reset: its label is the bot's first action.
    from rl_trainer.domains.minigrid import make_env

    env = make_env(GOTO[0], oracle=True)
    obs, info = env.reset(seed=3)
    assert first.request["state"]["image"] == obs["image"].tolist()
    assert (
        first.action
        == ("left", "right", "forward", "pickup", "drop", "toggle", "done")[info["oracle_action"]]
    )
    assert "options" not in first.request  # rendered later, in any options


def test_history_holds_the_last_n_actions_and_none_at_zero(tmp_path: Path) -> None:
    # n = 4 at step 3 once kept one action, not three (past[3 - 4:] is the last one).
    for n in (0, 2, 4):
        args = CollectArgs(out=tmp_path / f"h{n}.jsonl", envs=GOTO, seeds=(3,), history=n)
        path, _ = collect(args)
        examples = [e for e in read_examples([path]) if e.behaviour == "teacher"]
        assert len(examples) >= 5
        assert [len(e.request["history"]) for e in examples[:5]] == [min(n, i) for i in range(5)]


def test_requests_are_kept_once(tmp_path: Path) -> None:
    args = CollectArgs(out=tmp_path / "d.jsonl", envs=GOTO, seeds=(5,), epsilons=(0.0, 0.0))
    _, once = collect(args)
    _, twice = collect(CollectArgs(**{**args.__dict__, "dedupe": False}))
    assert twice == 2 * once


def test_held_out_seeds_share_no_episode_with_training() -> None:
    examples = [Example({"i": i}, "left", "oracle", "E", seed=i // 3) for i in range(60)]
    train, test = split_by_seed(examples, 0.25)
    assert test
    assert {e.seed for e in train}.isdisjoint({e.seed for e in test})
    assert len(train) + len(test) == 60


def test_the_answer_is_the_allowed_one_that_means_the_teachers_action() -> None:
    raw = minigrid_request()
    raw.pop("options", None)
    example = Example(raw, "forward", "oracle")
    primitive = request_with_options(example, TuneArgs(abstraction="primitive"))
    assert answer_for(example, primitive) == "forward"
    instruction = request_with_options(example, TuneArgs(abstraction="instruction"))
    answer = answer_for(example, instruction)
    assert answer == "go to the red ball"  # the rule's answer, which steps forward here
    impossible = Example(raw, "toggle", "oracle")  # nothing to open in view
    assert answer_for(impossible, instruction) is None


def test_a_hint_log_is_a_tuning_set(tmp_path: Path) -> None:
    from pydantic import TypeAdapter

    from hintrl_schemas import HintRequest

    log = HintLog(tmp_path / "hints.jsonl", max_bytes=1 << 20, backups=1)
    request = TypeAdapter(HintRequest).validate_python(minigrid_request())
    for action in ("forward", None):
        log.write(
            request,
            model_id="m",
            template_version="t",
            answer=action or "gibberish",
            action=action,
            distribution=None,
        )
    log.close()
    (example,) = from_logs([tmp_path / "hints.jsonl"])  # the invalid answer is left out
    assert example.action == "forward"
    assert example.teacher == "log"
    assert example.options == json.loads(request.options.model_dump_json())
    assert "options" not in example.request


def test_the_ceilings_inputs_are_the_view_direction_mission_and_history() -> None:
    from hint_tune.ceiling import features

    request = minigrid_request(history=["left", "forward"])
    x = features([request])
    assert x["image"].shape == (1, 7, 7, 3)
    assert x["direction"][0].tolist() == [
        float(i == request["state"]["direction"]) for i in range(4)
    ]
    assert x["mission"][0, : len(request["goal"].split())].all()
    assert x["history"][0].reshape(4, 7).argmax(1)[:2].tolist() == [0, 2]  # left, forward


def saved_states_file(tmp_path: Path) -> tuple[Path, list[SavedState]]:
    """A learner's states.jsonl: states the bot's own path never holds (balls at cells of
    its choosing), one where the bot gave up."""
    states = [
        SavedState(
            env=GOTO[0],
            seed=7,
            frame=100 * i,
            frames=900,
            oracle=None if i == 2 else ("left", "forward", "toggle")[i % 3],
            request={**request, "history": ["right"] * i},
        )
        for i, request in enumerate(distinct_requests(4))
    ]
    path = tmp_path / "run" / STATES_FILE
    path.parent.mkdir()
    path.write_text(states_jsonl(states))
    return path.parent, states


def test_a_dagger_round_labels_the_agents_states_with_the_oracles_action(tmp_path: Path) -> None:
    run, states = saved_states_file(tmp_path)
    args = CollectArgs(out=tmp_path / "d.jsonl", teacher="states", states=(run,))
    path, n = collect(args)
    examples = list(read_examples([path]))
    labelled = [s for s in states if s.oracle is not None]
    assert n == len(examples) == len(labelled) == 3  # the state without a label is left out
    for example, state in zip(examples, labelled, strict=True):
        # The request as the server would get it, less the run's options and any deadline.
        dropped = ("options", "deadline_ms")
        assert example.request == {k: v for k, v in state.request.items() if k not in dropped}
        assert example.action == state.oracle
        assert (example.behaviour, example.env_id, example.seed) == ("agent", GOTO[0], 7)


def test_the_oracles_paths_and_the_agents_states_mix(tmp_path: Path) -> None:
    run, _ = saved_states_file(tmp_path)
    args = CollectArgs(out=tmp_path / "d.jsonl", envs=GOTO, seeds=(3,), states=(run,))
    path, _ = collect(args)
    behaviours = [e.behaviour for e in read_examples([path])]
    assert behaviours.count("agent") == 3
    assert "teacher" in behaviours


def test_states_are_refused_where_they_would_be_ignored_or_missing(tmp_path: Path) -> None:
    with pytest.raises(SystemExit, match="teacher=states needs --states"):
        collect(CollectArgs(out=tmp_path / "d.jsonl", teacher="states"))
    with pytest.raises(SystemExit, match="--states is for teacher=states or oracle"):
        collect(CollectArgs(out=tmp_path / "d.jsonl", teacher="log", states=(tmp_path,)))
    with pytest.raises(SystemExit, match="no such file or folder"):
        collect(CollectArgs(out=tmp_path / "d.jsonl", teacher="states", states=(tmp_path / "x",)))
