"""Several hint servers: one killed mid-run costs no hint while the other serves."""

from __future__ import annotations

from collections.abc import Mapping

from hintrl_schemas import Hint
from rl_trainer.core.client import HintClient, HTTPTransport, Response
from tests.helpers import distinct_requests
from tests.processes import ServerProcess


class Logged:
    """A real connection that notes which server each call went to and whether it got there."""

    def __init__(self, url: str, log: list[tuple[str, bool]]) -> None:
        self.url, self.log = url, log
        self.inner = HTTPTransport(url, 2.0)

    def request(
        self, method: str, path: str, body: bytes | None, headers: Mapping[str, str]
    ) -> Response:
        try:
            response = self.inner.request(method, path, body, headers)
        except OSError:
            self.log.append((self.url, False))
            raise
        self.log.append((self.url, True))
        return response

    def close(self) -> None:
        self.inner.close()


def test_two_servers_one_killed_mid_run_and_no_hint_lost() -> None:
    a, b = ServerProcess("--backend", "mock"), ServerProcess("--backend", "mock")
    states = distinct_requests(64)
    log: list[tuple[str, bool]] = []
    answered: list[Hint] = []
    try:
        with HintClient(
            [a.url, b.url], timeout_s=2.0, transport=lambda url: Logged(url, log)
        ) as client:
            for step in range(40):
                if step == 20:
                    a.kill()
                    killed_at = len(log)
                answered += client.hints([states[(step * 4 + i) % 64] for i in range(4)])
    finally:
        a.stop()
        b.stop()
    assert len(answered) == 160
    assert all(h.available for h in answered), client.stats.fallbacks
    assert client.stats.fallbacks == {}
    before, after = log[:killed_at], log[killed_at:]
    assert {url for url, _ in before} == {a.url, b.url}  # round robin while both lived
    assert all(ok for _, ok in before)
    assert (a.url, False) in after  # the dead one was tried, refused, and the call went on
    assert client.stats.failovers >= 1
    assert sum(1 for url, ok in after if url == b.url and ok) == 20  # b answered every call
