"""The prompt lab's routes in-process: its files, its JSON and SVG, the key, the setting."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from typing import Any

from pydantic import SecretStr, TypeAdapter

from hint_server.domains import SERVER_DOMAINS, ServerDomain
from hint_server.settings import Settings
from hint_server.ui import SHELL_PATHS
from hintrl_schemas import DOMAINS, HintRequest

KEY = "lab-key-0123456789"
AUTH = {"authorization": f"Bearer {KEY}"}


def example(of: str = "minigrid", **changes: Any) -> dict[str, Any]:
    """The domain's example request with top-level fields replaced."""
    return {**DOMAINS[of].example, **changes}


async def test_the_page_loads_its_own_files_and_nothing_from_elsewhere(make_client: Any) -> None:
    async with make_client() as client:
        page = await client.get("/ui")
        assert page.status_code == 200
        assert page.headers["content-type"].startswith("text/html")
        linked = re.findall(r'(?:src|href)="([^"]+)"', page.text)
        assert linked, "the page links its script and style"
        for url in linked:
            if url.startswith("data:"):
                continue
            assert url.startswith("/ui/static/"), f"{url}: only the server's own files (offline)"
            asset = await client.get(url)
            assert asset.status_code == 200, url
            assert asset.content
        assert (
            (await client.get("/ui/static/lab.js"))
            .headers["content-type"]
            .startswith("text/javascript")
        )
        missing = await client.get("/ui/static/secrets.txt")
        assert missing.status_code == 404
        assert missing.json()["error"]["type"] == "not_found"


async def test_with_a_key_the_shell_is_open_and_every_data_route_needs_it(
    make_client: Any,
) -> None:
    async with make_client(Settings(api_key=SecretStr(KEY))) as client:
        for path in SHELL_PATHS - {"/ui/"}:
            assert (await client.get(path)).status_code == 200, path
        redirect = await client.get("/ui/")
        assert (redirect.status_code, redirect.headers["location"]) == (307, "http://hint/ui")
        guarded = [
            ("GET", "/ui/domains", None),
            ("POST", "/ui/state.svg", example()),
            ("POST", "/v1/prompt", example()),
            ("POST", "/v1/hint", example()),
        ]
        for method, path, body in guarded:
            refused = await client.request(method, path, json=body)
            assert refused.status_code == 401, path
            assert refused.json()["error"]["type"] == "unauthorized"
            allowed = await client.request(method, path, json=body, headers=AUTH)
            assert allowed.status_code == 200, path


async def test_the_setting_turns_the_lab_off(make_client: Any) -> None:
    async with make_client(Settings(ui_enabled=False)) as client:
        for path in ("/ui", "/ui/domains", "/ui/static/lab.js"):
            assert (await client.get(path)).status_code == 404, path
        assert (await client.post("/v1/prompt", json=example())).status_code == 200
    async with make_client(Settings(ui_enabled=False, api_key=SecretStr(KEY))) as client:
        assert (await client.get("/ui")).status_code == 401  # no longer an open path


async def test_domains_lists_each_domain_with_a_valid_example_and_its_options(
    make_client: Any,
) -> None:
    async with make_client() as client:
        listed = (await client.get("/ui/domains")).json()["domains"]
    assert [d["name"] for d in listed] == list(DOMAINS)
    for entry in listed:
        spec = DOMAINS[entry["name"]]
        assert entry["actions"] == list(spec.actions)
        TypeAdapter(HintRequest).validate_python(entry["example"])
        options = {o["name"]: o for o in entry["options"]}
        assert {"encoding", "prompting", "abstraction"} <= set(options)
        assert options["encoding"]["choices"] == list(spec.encodings)
        for option in options.values():
            assert option["default"] in option["choices"], option
            # Every choice is a value the domain accepts.
            for choice in option["choices"]:
                body = example(entry["name"], options={option["name"]: choice})
                TypeAdapter(HintRequest).validate_python(body)


async def test_state_svg_draws_the_requests_state(make_client: Any) -> None:
    async with make_client() as client:
        response = await client.post("/ui/state.svg", json=example())
    assert response.status_code == 200
    assert response.headers["content-type"].startswith("image/svg+xml")
    root = ET.fromstring(response.text)
    cells = root.findall(".//{http://www.w3.org/2000/svg}g[@class='cell']")
    assert len(cells) == 7 * 7
    ball = [c for c in cells if c.attrib["data-object"] == "ball"]
    assert [(c.attrib["data-x"], c.attrib["data-y"], c.attrib["data-color"]) for c in ball] == [
        ("2", "4", "red")
    ]


async def test_state_svg_answers_bad_input_with_the_error_envelope(make_client: Any) -> None:
    bad_state = {**DOMAINS["minigrid"].example["state"], "direction": 7}
    async with make_client() as client:
        response = await client.post("/ui/state.svg", json=example(state=bad_state))
        unknown = await client.post("/ui/state.svg", json=example(domain="chess"))
        not_json = await client.post(
            "/ui/state.svg", content=b"{", headers={"content-type": "application/json"}
        )
    assert response.status_code == 422
    assert response.json()["error"]["param"] == "state.direction"
    assert unknown.status_code == 422
    assert unknown.json()["error"]["param"] == "domain"
    assert not_json.status_code == 422
    assert not_json.json()["error"]["type"] == "invalid_request"


async def test_a_domain_that_draws_no_picture_says_so(make_client: Any, monkeypatch: Any) -> None:
    # A domain keeps ServerDomain's default picture (None) until it draws its own.
    monkeypatch.setattr(type(SERVER_DOMAINS["tictactoe"]), "picture", ServerDomain.picture)
    async with make_client() as client:
        listed = (await client.get("/ui/domains")).json()["domains"]
        drawn = await client.post("/ui/state.svg", json=example("tictactoe"))
        other = await client.post("/ui/state.svg", json=example("dond"))
    assert {d["name"]: d["picture"] for d in listed} == {
        name: name != "tictactoe" for name in DOMAINS
    }
    assert drawn.status_code == 404
    assert drawn.json()["error"]["param"] == "domain"
    assert other.status_code == 200
