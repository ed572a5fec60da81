from __future__ import annotations

import pytest
from pydantic import TypeAdapter

from hint_server.backends import BackendRequest, MockBackend
from hint_server.backends.mock import MALFORMED_ANSWER, MockBackendError
from hint_server.domains.minigrid import mock_rule
from hintrl_schemas import DOMAINS, HintRequest
from hintrl_schemas.domains.minigrid import ACTIONS, MinigridHintRequest, MinigridOptions
from tests.helpers import minigrid_request

single = TypeAdapter(HintRequest)
spec = DOMAINS["minigrid"]


def with_cell(x: int, y: int, cell: list[int], goal: str) -> MinigridHintRequest:
    request = minigrid_request(goal=goal)
    request["state"]["image"][x][y] = cell
    return MinigridHintRequest.model_validate(request)


@pytest.mark.parametrize(
    ("goal", "cell", "answer"),
    [
        ("go to the red ball", [6, 0, 0], "done"),
        ("pick up the red ball", [6, 0, 0], "pickup"),
        ("open the red door", [4, 0, 1], "toggle"),
    ],
)
def test_acts_on_the_target_right_ahead(goal: str, cell: list[int], answer: str) -> None:
    assert mock_rule(with_cell(3, 5, cell, goal)) == answer


def test_turns_towards_a_target_beside_and_walks_to_one_ahead() -> None:
    assert mock_rule(with_cell(5, 6, [5, 2, 0], "go to the blue key")) == "right"
    assert mock_rule(with_cell(0, 6, [5, 2, 0], "go to the blue key")) == "left"
    assert mock_rule(MinigridHintRequest.model_validate(minigrid_request())) == "forward"


def test_explores_when_the_target_is_not_in_view() -> None:
    assert mock_rule(
        MinigridHintRequest.model_validate(minigrid_request(goal="go to the green box"))
    ) == ("forward")
    blocked = with_cell(3, 5, [2, 5, 0], "go to the green box")
    assert mock_rule(blocked) == "right"


def test_following_its_hints_solves_go_to_obj() -> None:
    gym = pytest.importorskip("gymnasium")
    pytest.importorskip("minigrid")
    env = gym.make("BabyAI-GoToObj-v0")
    solved = 0
    for seed in range(20):
        obs, _ = env.reset(seed=seed)
        for _ in range(64):
            request = MinigridHintRequest.model_validate(
                {
                    "domain": "minigrid",
                    "goal": obs["mission"],
                    "state": {"image": obs["image"].tolist(), "direction": int(obs["direction"])},
                    "options": {"abstraction": "primitive"},
                }
            )
            obs, reward, terminated, truncated, _ = env.step(ACTIONS.index(mock_rule(request)))
            if terminated or truncated:
                solved += reward > 0
                break
    assert solved >= 18


async def test_faults_are_injected_at_their_rates() -> None:
    batch = [BackendRequest(single.validate_python(minigrid_request()), spec, None)] * 200
    malformed = MockBackend(malformed_rate=0.5, seed=1)
    answers = await malformed.propose(batch)
    bad = sum(a.text == MALFORMED_ANSWER for a in answers)
    assert 60 < bad < 140
    failing = MockBackend(failure_rate=1.0)
    with pytest.raises(MockBackendError):
        await failing.propose(batch)
    assert [a.text for a in await MockBackend().propose(batch[:2])] == ["forward", "forward"]


def test_put_next_to_starts_by_picking_the_object_up() -> None:
    goal = "put the red ball next to the blue key"
    assert mock_rule(with_cell(3, 5, [6, 0, 0], goal)) == "pickup"
    far = minigrid_request(goal=goal)  # the red ball two ahead, one to the left
    assert mock_rule(MinigridHintRequest.model_validate(far)) == "forward"
    subgoal = with_cell(3, 5, [6, 0, 0], goal).model_copy(
        update={"options": MinigridOptions(abstraction="subgoal")}
    )
    assert mock_rule(subgoal) == "Pickup(red ball)"


def test_put_next_to_then_carries_it_beside_the_other_object() -> None:
    goal = "put the red ball next to the blue key"
    carrying = minigrid_request(goal=goal)
    image = [[[1, 0, 0] for _ in range(7)] for _ in range(7)]
    image[3][6] = [6, 0, 0]  # the agent's own cell shows what it carries
    image[3][4] = [5, 2, 0]  # the blue key two ahead, a free cell between
    carrying["state"] = {"image": image, "direction": 0}
    assert mock_rule(MinigridHintRequest.model_validate(carrying)) == "drop"
    image[3][4] = [1, 0, 0]
    image[5][2] = [5, 2, 0]  # the key farther off, to the right
    assert mock_rule(MinigridHintRequest.model_validate(carrying)) == "forward"
