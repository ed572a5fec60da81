from __future__ import annotations

import copy

import pytest
from pydantic import TypeAdapter, ValidationError

from hint_server.errors import validation_error
from hintrl_schemas import DOMAINS, HintBatchRequest, HintRequest
from hintrl_schemas.domains import minigrid
from tests.helpers import minigrid_request

single = TypeAdapter(HintRequest)


def error_of(body: object) -> tuple[str, str | None]:
    with pytest.raises(ValidationError) as info:
        HintBatchRequest.model_validate(body)
    error = validation_error(info.value.errors())
    return error.message, error.param


def test_the_example_request_is_valid() -> None:
    request = single.validate_python(minigrid_request())
    assert isinstance(request, minigrid.MinigridHintRequest)
    assert request.domain == "minigrid"
    assert len(request.state.image) == 7
    assert [a.value for a in request.history] == ["left", "forward"]


def test_an_image_is_taken_exactly_as_minigrid_gives_it() -> None:
    gym = pytest.importorskip("gymnasium")
    pytest.importorskip("minigrid")
    env = gym.make("BabyAI-GoToObj-v0")
    obs, _ = env.reset(seed=1)
    request = single.validate_python(
        {
            "domain": "minigrid",
            "state": {"image": obs["image"].tolist(), "direction": int(obs["direction"])},
            "goal": obs["mission"],
        }
    )
    assert isinstance(request, minigrid.MinigridHintRequest)
    assert [list(map(list, column)) for column in request.state.image] == obs["image"].tolist()


def test_index_tables_agree_with_minigrid() -> None:
    constants = pytest.importorskip("minigrid.core.constants")
    actions = pytest.importorskip("minigrid.core.actions")
    assert list(minigrid.OBJECTS) == sorted(
        constants.OBJECT_TO_IDX, key=constants.OBJECT_TO_IDX.get
    )
    assert list(minigrid.COLORS) == sorted(constants.COLOR_TO_IDX, key=constants.COLOR_TO_IDX.get)
    assert list(minigrid.DOOR_STATES) == sorted(
        constants.STATE_TO_IDX, key=constants.STATE_TO_IDX.get
    )
    assert list(minigrid.ACTIONS) == [a.name for a in actions.Actions]


@pytest.mark.parametrize(
    ("mutate", "param", "words"),
    [
        (
            lambda r: r["state"]["image"][3][2].__setitem__(0, 11),
            "requests[0].state.image[3][2][0]",
            "less than or equal to 10",
        ),
        (
            lambda r: r["state"]["image"][0][1].__setitem__(1, 6),
            "requests[0].state.image[0][1][1]",
            "less than or equal to 5",
        ),
        (
            lambda r: r["state"]["image"][0][1].__setitem__(2, -1),
            "requests[0].state.image[0][1][2]",
            "greater than or equal to 0",
        ),
        (
            lambda r: r["state"]["image"][0][1].append(0),
            "requests[0].state.image[0][1]",
            "at most 3",
        ),
        (
            lambda r: r["state"]["image"][0].pop(),
            "requests[0].state.image",
            "column 0 has 6 cells, expected 7",
        ),
        (lambda r: r["state"]["image"].pop(), "requests[0].state.image", "odd size"),
        (
            lambda r: r["state"].__setitem__("direction", 4),
            "requests[0].state.direction",
            "less than or equal to 3",
        ),
        (
            lambda r: r["state"].__setitem__("direction", True),
            "requests[0].state.direction",
            "valid integer",
        ),
        (
            lambda r: r["state"]["image"][1][1].__setitem__(0, 1.0),
            "requests[0].state.image[1][1][0]",
            "valid integer",
        ),
        (lambda r: r.__setitem__("history", ["jump"]), "requests[0].history[0]", "'left'"),
        (lambda r: r.__setitem__("domain", "chess"), "requests[0].domain", "'minigrid'"),
        (lambda r: r.__setitem__("colour", "red"), "requests[0].colour", "Extra inputs"),
        (
            lambda r: r["options"].__setitem__("encoding", "png"),
            "requests[0].options.encoding",
            "'ascii'",
        ),
        (lambda r: r.__setitem__("deadline_ms", 0), "requests[0].deadline_ms", "greater than"),
    ],
)
def test_invalid_requests_name_the_wrong_field(mutate: object, param: str, words: str) -> None:
    request = minigrid_request()
    mutate(request)  # type: ignore[operator]
    message, got_param = error_of({"requests": [request]})
    assert got_param == param
    assert words in message
    assert message.startswith(param) or param in message


def test_batches_are_bounded() -> None:
    assert error_of({"requests": []})[1] == "requests"
    message, _ = error_of({"requests": [minigrid_request()] * 1025})
    assert "at most 1024" in message


def test_several_errors_are_all_counted() -> None:
    request = minigrid_request()
    request["state"]["direction"] = 9
    request["goal"] = 5
    message, _ = error_of({"requests": [request, copy.deepcopy(request)]})
    assert message.startswith("4 invalid fields")


def test_every_domain_names_its_actions_and_options() -> None:
    for name, spec in DOMAINS.items():
        assert spec.name == name
        assert len(set(spec.actions)) == len(spec.actions)
        assert spec.encodings
        assert spec.abstractions
        assert set(spec.option_choices()) >= {"encoding", "prompting", "abstraction"}


def test_every_domain_is_known_to_the_server_too() -> None:
    from hint_server.domains import SERVER_DOMAINS

    assert set(SERVER_DOMAINS) == set(DOMAINS)
