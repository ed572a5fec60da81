"""The trainer's HTTP client: a dead or broken server costs hints, never the run."""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping
from typing import Any

import orjson
import pytest

from hintrl_schemas import Hint, UnavailableReason
from rl_trainer.core.client import KEY_HEADER, HintClient, Response
from tests.helpers import free_port, minigrid_request

Handler = Callable[[str, str, bytes | None, Mapping[str, str]], Response]


class Fake:
    """A server's connection that hands each request to ``handler``."""

    def __init__(self, handler: Handler) -> None:
        self.handler = handler
        self.requests: list[tuple[str, str, bytes | None, dict[str, str]]] = []

    def request(
        self, method: str, path: str, body: bytes | None, headers: Mapping[str, str]
    ) -> Response:
        self.requests.append((method, path, body, dict(headers)))
        return self.handler(method, path, body, headers)

    def close(self) -> None:
        pass


def json_response(value: Any, status: int = 200, headers: Mapping[str, str] = {}) -> Response:
    return Response(status, dict(headers), orjson.dumps(value))


def fake(handler: Handler) -> Callable[[str], Fake]:
    return lambda url: Fake(handler)


class Clock:
    """The breakers' time, moved by the test."""

    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def test_a_dead_server_gives_neutral_hints_counted_and_then_the_breaker_stops_asking() -> None:
    attempts = 0

    def refuse(*_: Any) -> Response:
        nonlocal attempts
        attempts += 1
        raise ConnectionRefusedError("refused")

    with HintClient("http://dead", transport=fake(refuse), breaker_failures=2) as client:
        for _ in range(5):
            hints = client.hints([minigrid_request(), minigrid_request()])
            assert [h.available for h in hints] == [False, False]
            assert all(h.reason is UnavailableReason.unreachable for h in hints)
    assert attempts == 2  # then the breaker is open: no more connections
    assert client.stats.fallbacks["unreachable"] == 10
    assert client.stats.failures["breaker_open"] >= 3


def test_nothing_listening_on_the_port_is_survived() -> None:
    with HintClient(f"http://127.0.0.1:{free_port()}", timeout_s=0.5) as client:
        hints = client.hints([minigrid_request()])
    assert not hints[0].available
    assert client.stats.failures == {"ConnectionRefusedError": 1}


def test_a_server_error_or_a_body_that_is_not_hints_is_a_fallback() -> None:
    bodies = iter(
        [
            json_response({"error": {"type": "overloaded"}}, 503),
            json_response({"hints": [{"action": "left"}]}),
            json_response({"hints": []}),
        ]
    )
    with HintClient(
        "http://h", transport=fake(lambda *_: next(bodies)), breaker_failures=10
    ) as client:
        for _ in range(3):
            assert not client.hints([minigrid_request()])[0].available
    assert client.stats.failures == {"http_503": 1, "bad_body": 2}


def hint(action: int = 2, source: str = "mock") -> dict[str, Any]:
    return {"action": action, "action_name": "forward", "available": True, "source": source}


def test_hints_are_parsed_and_the_client_id_header_is_sent() -> None:
    connection = Fake(lambda *_: json_response({"hints": [hint()]}))
    with HintClient(
        "http://h", transport=lambda url: connection, client_id="trainer-7", api_key="k"
    ) as client:
        hints = client.hints([minigrid_request()])
    assert hints[0].action == 2
    method, path, body, headers = connection.requests[0]
    assert (method, path) == ("POST", "/v1/hints")
    assert body is not None
    assert orjson.loads(body) == {"requests": [minigrid_request()]}
    assert headers["x-client-id"] == "trainer-7"
    assert headers["authorization"] == "Bearer k"
    assert len(client.stats.latency_ms) == 1
    assert "x-min-confidence" not in headers  # the server's own gate


def test_the_trainers_confidence_gate_goes_with_every_call() -> None:
    from rl_trainer.running.parts import provider_for
    from rl_trainer.running.settings import method_label
    from rl_trainer.train import TrainArgs

    connection = Fake(lambda *_: json_response({"hints": [hint()]}))
    with HintClient("http://h", transport=lambda url: connection, min_confidence=0.8) as client:
        client.hints([minigrid_request()])
    assert connection.requests[0][3]["x-min-confidence"] == "0.8"
    args = TrainArgs(hints="llm", min_confidence=0.75)
    provider = provider_for(args, 0, "http://h")
    assert provider.client._headers["x-min-confidence"] == "0.75"  # type: ignore[union-attr]
    assert method_label(args) == "llm f=1 conf=0.75"  # a run of its own, apart from ungated


def test_a_server_that_misses_every_deadline_is_rested_longer_than_a_dead_one() -> None:
    calls = 0
    late = Hint.neutral(UnavailableReason.timeout).model_dump(mode="json")

    def answer(*_: Any) -> Response:
        nonlocal calls
        calls += 1
        return json_response({"hints": [late, late]})

    with HintClient(
        "http://slow", transport=fake(answer), timeout_s=0.6, breaker_failures=3, clock=Clock()
    ) as client:
        for _ in range(10):
            hints = client.hints([minigrid_request(), minigrid_request()])
            assert not any(h.available for h in hints)
    assert calls == 3  # then it is not asked again for a while
    assert client.stats.late_calls == 3
    assert client.breaker.state == "open"
    assert client.breaker.rest_s == 1.2  # two HTTP timeouts, not the 1 s after a refusal
    assert client.stats.fallbacks["timeout"] == 6
    assert client.stats.failures["breaker_open"] == 7


def test_a_timeout_is_a_neutral_hint_and_a_long_rest() -> None:
    def hang(*_: Any) -> Response:
        raise TimeoutError("timed out")

    with HintClient(
        "http://h", transport=fake(hang), timeout_s=0.5, breaker_failures=1, clock=Clock()
    ) as c:
        assert c.hints([minigrid_request()])[0].reason is UnavailableReason.timeout
        assert c.resting()
    assert c.breaker.rest_s == 1.0  # two HTTP timeouts, and never less than after a refusal
    assert c.stats.failures == {"timeout": 1}


def test_the_servers_usage_is_added_up() -> None:
    usage = {"model": "m1", "prompts": 2, "prompt_tokens": 600, "completion_tokens": 4}
    answer = json_response({"hints": [hint(), hint()], "usage": usage | {"model_ms": 12.5}})
    with HintClient("http://h", transport=fake(lambda *_: answer)) as client:
        client.hints([minigrid_request(), minigrid_request()])
        client.hints([minigrid_request(), minigrid_request()])
    assert client.stats.usage == {"prompt_tokens": 1200, "completion_tokens": 8, "model_ms": 25.0}
    assert client.stats.models == {"m1": 4}


def test_after_a_rest_one_probe_goes_out_and_the_rest_doubles_until_a_probe_answers() -> None:
    late = Hint.neutral(UnavailableReason.timeout).model_dump(mode="json")
    slow = True
    posts: list[float] = []
    clock = Clock()

    def answer(*_: Any) -> Response:
        posts.append(clock.now)
        return json_response({"hints": [late if slow else hint()]})

    with HintClient(
        "http://h", transport=fake(answer), timeout_s=1.0, breaker_failures=2, clock=clock
    ) as client:

        def call_at(t: float) -> Hint:
            clock.now = 1000.0 + t
            return client.hints([minigrid_request()])[0]

        call_at(0)
        call_at(0)  # the second failure in a row: rested for the base, two timeouts
        assert client.breaker.rest_s == 2.0
        call_at(1.9)
        assert len(posts) == 2  # resting: nothing sent
        for t, rest in ((2.0, 4.0), (6.0, 8.0), (14.0, 10.0), (24.0, 10.0)):
            call_at(t)  # the one probe after the rest fails: twice the rest, capped
            assert client.breaker.rest_s == rest
            call_at(t + 0.5)  # no second probe while resting again
        assert [p - 1000.0 for p in posts] == [0, 0, 2.0, 6.0, 14.0, 24.0]
        slow = False  # the server recovers: used again at the next probe, 10 s later at most
        assert call_at(34.0).available
        assert client.breaker.state == "closed"
        assert call_at(34.1).available
        slow = True  # slow again: the rest starts from its base, not from the cap
        call_at(35.0)
        call_at(35.0)
    assert client.breaker.rest_s == 2.0
    assert client.stats.rests == 6


def test_a_refused_probe_costs_nothing_so_the_rest_after_it_does_not_grow() -> None:
    clock = Clock()

    def refuse(*_: Any) -> Response:
        raise ConnectionRefusedError("down")

    with HintClient(
        "http://h", transport=fake(refuse), breaker_failures=1, breaker_reset_s=1.0, clock=clock
    ) as client:
        for t in range(5):
            clock.now = 1000.0 + t
            client.hints([minigrid_request()])
            assert client.breaker.rest_s == 1.0
    assert client.stats.failures["ConnectionRefusedError"] == 5  # one probe a second


def test_the_cap_on_the_rest_follows_the_deadline() -> None:
    with HintClient("http://h", transport=fake(lambda *_: json_response({})), timeout_s=3.0) as c:
        assert c.breaker.cap_s == 30.0
    with HintClient("http://h", transport=fake(lambda *_: json_response({})), timeout_s=0.5) as c:
        assert c.breaker.cap_s == 5.0


# Several servers ---------------------------------------------------------------------------


def test_calls_go_round_robin_and_a_refused_call_goes_at_once_to_the_next_server() -> None:
    seen: list[str] = []
    dead = {"http://b"}

    def server(url: str) -> Fake:
        def answer(*_: Any) -> Response:
            seen.append(url)
            if url in dead:
                raise ConnectionRefusedError(url)
            return json_response({"hints": [hint()]})

        return Fake(answer)

    with HintClient(["http://a", "http://b", "http://c"], transport=server) as client:
        hints = [client.hints([minigrid_request()])[0] for _ in range(6)]
    assert all(h.available for h in hints)  # no hint lost to the dead one
    # a, b (refused, so c at once), c, a, b (its breaker not open yet: refused, c), c, ...
    assert seen[:5] == ["http://a", "http://b", "http://c", "http://c", "http://a"]
    assert client.stats.failovers >= 2
    assert not client.resting()


# The near cache ----------------------------------------------------------------------------


class KeyedServer:
    """A server that publishes its key parameters; ``model`` may change between calls."""

    def __init__(self) -> None:
        self.model = "model-a"
        self.posts = 0
        self.answer: dict[str, Any] = hint()

    def key(self) -> dict[str, Any]:
        return {
            "id": f"id-{self.model}",
            "model": self.model,
            "decoding": {},
            "templates": {"minigrid": "t1"},
        }

    def __call__(self, method: str, path: str, body: bytes | None, _: Any) -> Response:
        if path == "/readyz":
            return json_response({"status": "ready", "key": self.key()})
        self.posts += 1
        assert body is not None
        n = len(orjson.loads(body)["requests"])
        return json_response({"hints": [self.answer] * n}, headers={KEY_HEADER: self.key()["id"]})


def test_near_hits_skip_the_round_trip_and_are_counted() -> None:
    server = KeyedServer()
    other = minigrid_request(goal="go to the blue key")
    with HintClient("http://h", transport=fake(server), near_cache=100) as client:
        client.hints([minigrid_request(), other])
        again = client.hints([minigrid_request(deadline_ms=50), other])  # deadline: not in key
        mixed = client.hints([minigrid_request(), minigrid_request(goal="new")])
    assert server.posts == 2  # the second call sent nothing
    assert [h.action for h in again] == [2, 2]
    assert len(mixed) == 2
    assert client.stats.near_hits == 3
    assert client.stats.sources == {"mock": 3}
    assert client.stats.hints == 6


def test_the_near_key_is_the_servers_key() -> None:
    from hint_server.backends import MockBackend
    from hint_server.prompts import template_version
    from hintrl_schemas import DOMAINS, cache_key
    from hintrl_schemas.cache_key import to_wire

    backend = MockBackend()
    spec = DOMAINS["minigrid"]
    params = {
        "id": "x",
        "model": backend.model_id,
        "decoding": dict(backend.decoding),
        "templates": {"minigrid": template_version(spec)},
    }

    def answer(method: str, path: str, *_: Any) -> Response:
        return json_response({"status": "ready", "key": params})

    request = minigrid_request(history=["left"], options={"encoding": "natural"})
    server_key = cache_key(
        to_wire(spec.request_model.model_validate(request)),
        model_id=backend.model_id,
        template_version=template_version(spec),
        decoding=backend.decoding,
    )
    with HintClient("http://h", transport=fake(answer), near_cache=10) as client:
        keys = client._near_keys([orjson.dumps(request)], client._servers[0])
    assert keys == [server_key]


def test_a_model_change_empties_the_near_cache() -> None:
    server = KeyedServer()
    with HintClient(
        "http://h", transport=fake(server), near_cache=100, key_refresh_s=1e9
    ) as client:
        client.hints([minigrid_request()])
        client.hints([minigrid_request()])
        assert server.posts == 1
        server.model = "model-b"
        server.answer = hint(action=1)
        # A miss tells of the new model in its header: the near cache is emptied, and the
        # old model's answer is not given again.
        client.hints([minigrid_request(goal="another")])
        again = client.hints([minigrid_request()])
    assert client.stats.near_invalidations == 1
    assert server.posts == 3
    assert again[0].action == 1


def test_the_key_parameters_are_read_again_after_key_refresh_s() -> None:
    server = KeyedServer()
    with HintClient("http://h", transport=fake(server), near_cache=100, key_refresh_s=0) as c:
        c.hints([minigrid_request()])
        server.model = "model-b"
        c.hints([minigrid_request()])  # every call rereads /readyz here
    assert c.stats.near_invalidations == 1
    assert server.posts == 2


def test_neutral_hints_never_enter_the_near_cache() -> None:
    server = KeyedServer()
    server.answer = Hint.neutral(UnavailableReason.invalid_output).model_dump(mode="json")
    with HintClient("http://h", transport=fake(server), near_cache=100) as client:
        for _ in range(3):
            assert not client.hints([minigrid_request()])[0].available
    assert server.posts == 3
    assert client.near is not None
    assert len(client.near) == 0
    assert client.stats.near_hits == 0


def test_without_key_parameters_there_is_no_near_cache() -> None:
    def old_server(method: str, path: str, *_: Any) -> Response:
        if path == "/readyz":
            return json_response({"status": "ready"})  # an older server
        return json_response({"hints": [hint()]})

    with HintClient("http://h", transport=fake(old_server), near_cache=100) as client:
        client.hints([minigrid_request()])
        client.hints([minigrid_request()])
    assert client.stats.near_hits == 0
    assert client.stats.sources == {"mock": 2}


def test_while_every_server_rests_the_near_cache_still_answers_what_it_knows() -> None:
    server = KeyedServer()
    up = True

    def flaky(method: str, path: str, body: bytes | None, headers: Any) -> Response:
        if not up:
            raise ConnectionRefusedError("down")
        return server(method, path, body, headers)

    with HintClient(
        "http://h", transport=fake(flaky), near_cache=100, breaker_failures=1
    ) as client:
        client.hints([minigrid_request()])
        up = False
        client.hints([minigrid_request(goal="unseen")])  # refused: the breaker opens
        assert client.resting()
        known, unseen = client.hints([minigrid_request(), minigrid_request(goal="other")])
    assert known.available
    assert unseen.reason is UnavailableReason.unreachable
    assert client.stats.failures == {"ConnectionRefusedError": 1, "breaker_open": 1}


def test_a_batch_answered_with_hits_and_overloaded_misses_is_no_breaker_failure() -> None:
    # The server's answer to a batch whose misses its queue could not take: the hit, and
    # the neutral `overloaded` hint for the miss (a batch with no hit is a 503, a failure).
    overloaded = Hint.neutral(UnavailableReason.overloaded).model_dump(mode="json")

    def answer(*_: Any) -> Response:
        return json_response({"hints": [hint(source="cache"), overloaded]})

    with HintClient("http://busy", transport=fake(answer), breaker_failures=2) as client:
        for _ in range(5):
            hit, miss = client.hints([minigrid_request(), minigrid_request()])
            assert hit.available
            assert miss.reason is UnavailableReason.overloaded
    assert client.breaker.state == "closed"
    assert client.breaker.failures == 0
    assert client.stats.failures == {}
    assert client.stats.sent == 5  # never rested: every call reached the server
    assert client.stats.fallbacks["overloaded"] == 5


# Late answers --------------------------------------------------------------------------------


class SlowServer(KeyedServer):
    """Misses a call's deadline unless it is longer than ``needs_ms``; ``gate`` holds the
    late calls until the test opens it."""

    def __init__(self, needs_ms: int) -> None:
        super().__init__()
        self.needs_ms = needs_ms
        self.deadlines: list[int] = []
        self.gate = threading.Event()
        self.gate.set()

    def __call__(self, method: str, path: str, body: bytes | None, headers: Any) -> Response:
        if path == "/readyz":
            return super().__call__(method, path, body, headers)
        assert body is not None
        requests = orjson.loads(body)["requests"]
        deadline = requests[0]["deadline_ms"]
        self.deadlines.append(deadline)
        if deadline < self.needs_ms:
            late = Hint.neutral(UnavailableReason.timeout).model_dump(mode="json")
            return json_response({"hints": [late] * len(requests)})
        assert self.gate.wait(10)
        return super().__call__(method, path, body, headers)


def test_an_answer_that_missed_its_deadline_enters_the_near_cache_when_it_lands() -> None:
    server = SlowServer(needs_ms=4000)
    with HintClient(
        "http://h", transport=fake(server), near_cache=100, timeout_s=3.0, breaker_failures=9
    ) as client:
        first = client.hints([minigrid_request(deadline_ms=2500), minigrid_request(goal="b")])
        assert [h.reason for h in first] == [UnavailableReason.timeout] * 2
        client.settle(10)
        again = client.hints([minigrid_request(deadline_ms=2500), minigrid_request(goal="b")])
    assert [h.action for h in again] == [2, 2]  # answered by the near cache
    assert server.deadlines == [2500, 30_000]  # the late call waited ten HTTP timeouts
    assert client.stats.late_sent == 1
    assert client.stats.late_answers == 2
    assert client.stats.near_hits == 2


def test_at_most_one_late_call_is_in_flight_per_server() -> None:
    server = SlowServer(needs_ms=4000)
    server.gate.clear()
    with HintClient(
        "http://h", transport=fake(server), near_cache=100, timeout_s=3.0, breaker_failures=9
    ) as client:
        client.hints([minigrid_request(goal="a", deadline_ms=2500)])
        client.hints([minigrid_request(goal="b", deadline_ms=2500)])  # one late call waits
        assert client.stats.late_dropped == 1
        server.gate.set()
        client.settle(10)
        client.hints([minigrid_request(goal="c", deadline_ms=2500)])  # that one has landed
        client.settle(10)
    assert client.stats.late_sent == 2
    assert server.deadlines == [2500, 30_000, 2500, 2500, 30_000]


def test_a_late_call_that_fails_is_counted_never_raised() -> None:
    server = SlowServer(needs_ms=4000)

    def broken(method: str, path: str, body: bytes | None, headers: Any) -> Response:
        if body is not None and b"30000" in body:
            raise ConnectionResetError("gone")
        return server(method, path, body, headers)

    with HintClient("http://h", transport=fake(broken), near_cache=100, timeout_s=3.0) as c:
        c.hints([minigrid_request(deadline_ms=2500)])
        c.settle(10)
        assert not c.hints([minigrid_request(deadline_ms=2500)])[0].available
    assert c.stats.failures["late_call"] == 1
    assert c.stats.late_answers == 0


# The server's student (issue 28) ---------------------------------------------------------------


def student_hint(action: int = 2) -> dict[str, Any]:
    return hint(action, source="student") | {
        "distribution": {"left": 0.1, "right": 0.1, "forward": 0.8},
        "confidence": 0.8,
    }


UNSURE = Hint.neutral(UnavailableReason.unsure).model_dump(mode="json")


def test_a_students_answer_never_enters_the_near_cache() -> None:
    server = KeyedServer()
    server.answer = student_hint()
    with HintClient("http://h", transport=fake(server), near_cache=100) as client:
        for _ in range(3):
            assert client.hints([minigrid_request()])[0].source.value == "student"
        server.answer = hint(source="model")  # the model's answer, once it has labelled it
        client.hints([minigrid_request()])
        again = client.hints([minigrid_request()])
    assert server.posts == 4  # every student answer was asked again; the model's was kept
    assert again[0].source.value == "model"
    assert client.stats.near_hits == 1
    assert client.stats.sources == {"student": 3, "model": 1}


def test_a_late_call_the_student_answers_leaves_the_near_cache_empty() -> None:
    server = SlowServer(needs_ms=4000)
    server.answer = student_hint()
    with HintClient(
        "http://h", transport=fake(server), near_cache=100, timeout_s=3.0, breaker_failures=9
    ) as client:
        client.hints([minigrid_request(deadline_ms=2500)])
        client.settle(10)
    assert client.stats.late_sent == 1
    assert client.stats.late_answers == 0
    assert client.near is not None
    assert len(client.near) == 0


@pytest.mark.parametrize("source", ["fallback", "student"])
def test_a_call_the_student_was_unsure_of_throughout_rests_no_server(source: str) -> None:
    unsure = UNSURE | {"source": source}
    server = KeyedServer()
    server.answer = unsure
    with HintClient(
        "http://h", transport=fake(server), near_cache=100, breaker_failures=1, clock=Clock()
    ) as client:
        for _ in range(5):
            hints = client.hints([minigrid_request(), minigrid_request(goal="b")])
            assert [h.reason for h in hints] == [UnavailableReason.unsure] * 2
        client.settle(10)
    assert server.posts == 5  # a timeout-only call would have rested it after the first
    assert client.breaker.state == "closed"
    assert client.stats.late_calls == 0
    assert client.stats.late_sent == 0  # the server asks its model itself: no late call
    assert client.stats.rests == 0
    assert client.stats.fallbacks == {"unsure": 10}
    assert client.stats.sources == {"fallback": 10}  # a neutral hint is no student answer


def test_the_timeout_only_call_still_rests_the_server_beside_the_unsure_one() -> None:
    late = Hint.neutral(UnavailableReason.timeout).model_dump(mode="json")
    answers = iter([[UNSURE, UNSURE], [late, late]])
    with HintClient(
        "http://h",
        transport=fake(lambda *_: json_response({"hints": next(answers)})),
        breaker_failures=1,
        clock=Clock(),
    ) as client:
        client.hints([minigrid_request(), minigrid_request()])
        assert not client.resting()
        client.hints([minigrid_request(), minigrid_request()])
        assert client.resting()
    assert client.stats.late_calls == 1


STUDENT_STATUS = {
    "enabled": True,
    "students": [
        {
            "id": "ab12",
            "domain": "minigrid",
            "labels": 640,
            "agreement": 0.71,
            "recent_agreement": 0.83,
            "answers": 900,
            "unsure": 120,
        }
    ],
    "teacher": {"calls": 640, "queued": 3, "dropped": 0, "skipped_budget": 12},
    "prompt_cache": {"hits": 10, "misses": 640},
    "model_prompts": 640,
}


def test_the_student_status_is_the_first_servers_with_the_key() -> None:
    first = Fake(lambda *_: json_response(STUDENT_STATUS))
    second = Fake(lambda *_: json_response({"enabled": False}))
    connections = {"http://a": first, "http://b": second}
    with HintClient(
        ["http://a", "http://b"], transport=lambda url: connections[url], api_key="k"
    ) as client:
        assert client.student_status() == STUDENT_STATUS
    method, path, body, headers = first.requests[0]
    assert (method, path, body) == ("GET", "/v1/student", None)
    assert headers["authorization"] == "Bearer k"
    assert second.requests == []


def test_no_student_status_from_an_older_server_a_gone_one_or_a_bad_body() -> None:
    def gone(*_: Any) -> Response:
        raise ConnectionRefusedError("refused")

    def hang(*_: Any) -> Response:
        raise TimeoutError("timed out")

    for handler in (
        lambda *_: json_response({"detail": "Not Found"}, 404),
        gone,
        hang,
        lambda *_: Response(200, {}, b"<html>"),
        lambda *_: json_response([1, 2]),
    ):
        with HintClient("http://h", transport=fake(handler)) as client:
            assert client.student_status() is None
