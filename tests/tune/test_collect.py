"""hint-tune collect and the tuning set: teachers, ε-greedy coverage, splits, answers."""

from __future__ import annotations

import json
from pathlib import Path

from hint_server.hint_log import HintLog
from hint_tune.collect import CollectArgs, collect, from_logs
from hint_tune.data import Example, read_examples, split_by_seed
from hint_tune.train import TuneArgs, answer_for, request_with_options
from tests.helpers import minigrid_request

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
