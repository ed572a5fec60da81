"""The prompt lab (``/ui``) in a real browser: Debian's chromium, driven by selenium.

Against the real ``hint-server --backend mock`` process (with an API key, typed into the
page): a Minigrid example drawn, prompted and answered, a pasted state, a bad one, compare
mode with its screenshot, and every registered domain's example. The mock answers without a
distribution, so one test serves the app with a scoring stand-in for a model (in this
process, through uvicorn) to see the page draw a distribution's bars.
"""

from __future__ import annotations

import json
import re
import shutil
import tempfile
import threading
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import httpx
import pytest
from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.by import By
from selenium.webdriver.common.keys import Keys
from selenium.webdriver.remote.webdriver import WebDriver
from selenium.webdriver.remote.webelement import WebElement
from selenium.webdriver.support.ui import Select, WebDriverWait

from hint_server.app import create_app
from hint_server.backends import BackendAnswer, BackendRequest, MockBackend
from hint_server.domains import server_domain
from hint_server.parsing import parse_answer
from hint_server.settings import Settings
from hintrl_schemas import DOMAINS, HintSource
from tests.helpers import free_port
from tests.processes import IN_CI, ServerProcess, wait_until

pytestmark = pytest.mark.browser

KEY = "lab-browser-key-42"
WAIT_S = 20

CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    # This machine's closed network refuses Chromium's own background connections; without
    # these it waits on them.
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)


def chromium_paths() -> tuple[str, str]:
    """Debian's chromium and its chromedriver; a skip (a failure in CI) without them."""
    chromium, driver = shutil.which("chromium"), shutil.which("chromedriver")
    if chromium is None or driver is None:
        reason = (
            "Debian's chromium and chromium-driver are not installed "
            "(apt-get install -y chromium chromium-driver; .ci/run installs them)"
        )
        if IN_CI:
            pytest.fail(reason)
        pytest.skip(reason)
    return chromium, driver


def start_chromium(user_data_dir: Path, width: int = 1600, height: int = 1000) -> WebDriver:
    """Headless chromium on a fresh profile, through the system's chromedriver (selenium's
    own driver download cannot work offline)."""
    chromium, driver = chromium_paths()
    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for flag in (*CHROMIUM_FLAGS, f"--user-data-dir={user_data_dir}"):
        options.add_argument(flag)
    options.add_argument(f"--window-size={width},{height}")
    return webdriver.Chrome(service=Service(driver), options=options)


def full_page_screenshot(driver: WebDriver, path: Path) -> None:
    """The whole page, not only the window: the window grows to the page's height first."""
    width = driver.get_window_size()["width"]
    height = driver.execute_script("return document.documentElement.scrollHeight")
    driver.set_window_size(width, int(height) + 120)  # the headless window's own frame
    driver.execute_script("window.scrollTo(0, 0)")
    assert driver.save_screenshot(str(path))


@pytest.fixture(scope="module")
def server() -> Iterator[ServerProcess]:
    process = ServerProcess("--backend", "mock", env={"HINT_API_KEY": KEY})
    yield process
    process.stop()


@pytest.fixture
def browser(tmp_path: Path) -> Iterator[WebDriver]:
    driver = start_chromium(tmp_path / "profile")
    try:
        yield driver
    finally:
        driver.quit()


def wait(driver: WebDriver) -> WebDriverWait[WebDriver]:
    return WebDriverWait(driver, WAIT_S)


def idle(driver: WebDriver) -> None:
    """Until the page's last action (its buttons' work) has finished."""
    wait(driver).until(
        lambda d: d.find_element(By.TAG_NAME, "body").get_attribute("data-busy") == "false"
    )


def text_of(driver: WebDriver | WebElement, css: str) -> str:
    return driver.find_element(By.CSS_SELECTOR, css).get_attribute("textContent") or ""


def open_lab(driver: WebDriver, url: str, key: str | None = KEY) -> None:
    driver.get(f"{url}/ui")
    idle(driver)
    if key is not None:
        driver.find_element(By.ID, "api-key").send_keys(key, Keys.TAB)  # TAB: the change event
    wait(driver).until(lambda d: d.find_elements(By.CSS_SELECTOR, "#domain option"))
    idle(driver)


def ask(driver: WebDriver) -> None:
    driver.find_element(By.ID, "ask").click()
    idle(driver)
    error = driver.find_element(By.ID, "error")
    assert not error.is_displayed(), error.text


def replace_text(element: WebElement, text: str) -> None:
    element.clear()
    element.send_keys(text)


def page_request(example: Mapping[str, Any]) -> dict[str, Any]:
    """The request the page builds from an example: the form's deadline replaces its own."""
    return {**example, "deadline_ms": 5000}


def test_minigrid_example_is_drawn_prompted_and_answered(
    server: ServerProcess, browser: WebDriver
) -> None:
    browser.get(f"{server.url}/ui")
    idle(browser)
    error = browser.find_element(By.ID, "error")
    assert error.is_displayed()
    assert "API key" in error.text  # the key is needed for any data
    open_lab(browser, server.url)
    assert not browser.find_element(By.ID, "error").is_displayed()
    # With the key, the first domain's example is asked at once.
    assert Select(browser.find_element(By.ID, "domain")).first_selected_option.text == "minigrid"
    assert text_of(browser, "#answer .action") == "forward"
    browser.find_element(By.ID, "load-example").click()
    ask(browser)

    # The picture: the 7×7 view, the red ball where the example has it, the agent's arrow.
    cells = browser.find_elements(By.CSS_SELECTOR, "#svg svg g.cell")
    assert len(cells) == 49
    ball = browser.find_element(By.CSS_SELECTOR, "#svg g.cell[data-object='ball']")
    assert (ball.get_attribute("data-x"), ball.get_attribute("data-y")) == ("2", "4")
    assert browser.find_element(By.CSS_SELECTOR, "#svg polygon.agent").is_displayed()

    # The prompt: exactly the server's, split at its prefix, with its cache key.
    expected = httpx.post(
        f"{server.url}/v1/prompt",
        json=page_request(DOMAINS["minigrid"].example),
        headers=server.headers,
    ).json()
    prefix, suffix = text_of(browser, "#prompt .prefix"), text_of(browser, "#prompt .suffix")
    assert prefix + suffix == expected["prompt"]
    assert len(prefix) == expected["prefix_chars"] > 0
    assert "Goal: go to the red ball" in suffix
    assert expected["cache_key"] in text_of(browser, "#prompt-meta")
    assert "this backend has no tokenizer" in text_of(browser, "#prompt-meta")  # the mock's

    # The answer: the mock's rule walks toward the ball; then the same state is a cache hit.
    assert text_of(browser, "#answer .action") == "forward"
    assert text_of(browser, "#answer .source") in ("mock", "cache")
    assert "ms on the server" in text_of(browser, "#answer")
    assert browser.find_elements(By.CSS_SELECTOR, "#answer .no-distribution")
    ask(browser)
    assert text_of(browser, "#answer .source") == "cache"


def test_a_pasted_state_is_drawn_and_answered_and_a_bad_one_names_its_field(
    server: ServerProcess, browser: WebDriver
) -> None:
    open_lab(browser, server.url)
    state = json.loads(json.dumps(DOMAINS["minigrid"].example["state"]))
    state["image"][2][4] = [1, 0, 0]
    state["image"][3][5] = [6, 0, 0]  # the red ball now directly ahead of the agent
    replace_text(browser.find_element(By.ID, "state"), json.dumps(state))
    ask(browser)
    ball = browser.find_element(By.CSS_SELECTOR, "#svg g.cell[data-object='ball']")
    assert (ball.get_attribute("data-x"), ball.get_attribute("data-y")) == ("3", "5")
    assert text_of(browser, "#answer .action") == "done"  # a go-to is done in front of it

    state["direction"] = 9
    replace_text(browser.find_element(By.ID, "state"), json.dumps(state))
    browser.find_element(By.ID, "ask").click()
    idle(browser)
    error = browser.find_element(By.ID, "error")
    assert error.is_displayed()
    assert "state.direction" in error.text

    replace_text(browser.find_element(By.ID, "state"), "{not json")
    browser.find_element(By.ID, "ask").click()
    idle(browser)
    assert "the state is not JSON" in browser.find_element(By.ID, "error").text


def test_compare_mode_answers_every_encoding_of_one_state(
    server: ServerProcess, browser: WebDriver, tmp_path: Path
) -> None:
    open_lab(browser, server.url)
    Select(browser.find_element(By.ID, "domain")).select_by_value("minigrid")
    Select(browser.find_element(By.ID, "vary")).select_by_value("encoding")
    browser.find_element(By.ID, "compare").click()
    idle(browser)
    assert not browser.find_element(By.ID, "error").is_displayed()
    cards = browser.find_elements(By.CSS_SELECTOR, "#cards .card")
    encodings = list(DOMAINS["minigrid"].encodings)
    assert [c.get_attribute("data-choice") for c in cards] == encodings
    prompts = set()
    for card in cards:
        assert text_of(card, ".action") == "forward"
        assert text_of(card, ".source") in ("mock", "cache")
        prompts.add(text_of(card, "pre.prompt"))
    assert len(prompts) == len(encodings)  # one state, a different prompt per encoding
    assert len(browser.find_elements(By.CSS_SELECTOR, "#svg g.cell")) == 49

    Select(browser.find_element(By.ID, "vary")).select_by_value("prompting")
    browser.find_element(By.ID, "compare").click()
    idle(browser)
    cards = browser.find_elements(By.CSS_SELECTOR, "#cards .card")
    assert [c.get_attribute("data-choice") for c in cards] == ["zero_shot", "few_shot", "cot"]

    shot = tmp_path / "prompt-lab-compare.png"
    full_page_screenshot(browser, shot)
    assert shot.read_bytes().startswith(b"\x89PNG")
    assert shot.stat().st_size > 20_000  # a drawn page, not a blank one


@pytest.mark.parametrize("name", list(DOMAINS))
def test_every_domains_example_is_drawn_prompted_and_answered(
    server: ServerProcess, browser: WebDriver, name: str
) -> None:
    open_lab(browser, server.url)
    Select(browser.find_element(By.ID, "domain")).select_by_value(name)
    idle(browser)
    ask(browser)
    assert browser.find_elements(By.CSS_SELECTOR, "#svg svg g.cell") or (
        "No picture for this domain yet" in text_of(browser, "#svg")
    )
    example = DOMAINS[name].example
    expected = httpx.post(
        f"{server.url}/v1/hint", json=page_request(example), headers=server.headers
    ).json()
    assert text_of(browser, "#answer .action") == expected["action_name"]
    prompt = text_of(browser, "#prompt")
    assert prompt.startswith(text_of(browser, "#prompt .prefix"))
    # The domain's own options are in the form, each set to the example's value.
    for option, value in example.get("options", {}).items():
        select = browser.find_element(By.ID, f"option-{option}")
        assert json.loads(select.get_attribute("value") or "null") == value


def test_tictactoe_board_and_its_own_options(server: ServerProcess, browser: WebDriver) -> None:
    open_lab(browser, server.url)
    Select(browser.find_element(By.ID, "domain")).select_by_value("tictactoe")
    idle(browser)
    ask(browser)
    cells = browser.find_elements(By.CSS_SELECTOR, "#svg svg g.cell")
    assert [c.get_attribute("data-cell") for c in cells] == [str(k) for k in range(9)]
    example = DOMAINS["tictactoe"].example
    marks = [c.get_attribute("data-mark") for c in cells]
    assert marks == example["state"]["board"]
    legal = ", ".join(map(str, example["state"]["legal"]))
    assert text_of(browser, "#prompt-meta dd[data-meta='allowed']") == legal

    # The domain's own option: without the legal moves listed, every cell is an answer.
    Select(browser.find_element(By.ID, "option-available_actions")).select_by_value("false")
    ask(browser)
    allowed = text_of(browser, "#prompt-meta dd[data-meta='allowed']")
    assert allowed == ", ".join(str(k) for k in range(9))
    vary = [
        o.get_attribute("value") for o in browser.find_elements(By.CSS_SELECTOR, "#vary option")
    ]
    assert {"encoding", "prompting", "task_description", "available_actions"} <= set(vary)

    Select(browser.find_element(By.ID, "vary")).select_by_value("encoding")
    browser.find_element(By.ID, "compare").click()
    idle(browser)
    cards = browser.find_elements(By.CSS_SELECTOR, "#cards .card")
    assert [c.get_attribute("data-choice") for c in cards] == list(DOMAINS["tictactoe"].encodings)
    for card in cards:
        assert text_of(card, ".action") in {str(k) for k in range(9)}


class ScoringBackend(MockBackend):
    """A stand-in for a scoring model: the mock's answer, with a distribution that favours it
    three to one over each other allowed answer, summed per action as the real one does."""

    model_id = "scoring-stand-in-v1"
    source = HintSource.model

    async def propose(self, batch: Sequence[BackendRequest]) -> list[BackendAnswer]:
        answers = []
        for item in batch:
            domain = server_domain(item.domain.name)
            best = domain.mock_rule(item.request)
            parsed = parse_answer(item.domain, item.request, BackendAnswer(best))
            best_action = parsed.action_name if parsed is not None else None
            weights: dict[str, float] = {}
            for candidate in domain.candidates(item.request):
                action = domain.to_action(item.request, candidate)
                if action is not None:
                    weight = 3.0 if action == best_action else 1.0
                    weights[action] = weights.get(action, 0.0) + weight
            total = sum(weights.values())
            answers.append(BackendAnswer(best, {a: w / total for a, w in weights.items()}))
        return answers

    def count_tokens(self, text: str) -> int | None:
        return len(text.split())


@pytest.fixture
def scoring_server() -> Iterator[str]:
    import uvicorn

    port = free_port()
    app = create_app(Settings(), backend=ScoringBackend())
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_config=None))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    try:
        wait_until(lambda: server.started, 30, "the in-process server did not start")
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        thread.join(timeout=15)


def test_a_distribution_is_drawn_as_bars_over_the_allowed_answers(
    scoring_server: str, browser: WebDriver
) -> None:
    open_lab(browser, scoring_server, key=None)
    Select(browser.find_element(By.ID, "domain")).select_by_value("minigrid")
    idle(browser)
    # Primitive answers: the default (instructions) can map every answer to one action. The
    # page's option values are JSON.
    abstraction = Select(browser.find_element(By.ID, "option-abstraction"))
    abstraction.select_by_value('"primitive"')
    ask(browser)
    request = page_request(DOMAINS["minigrid"].example)
    request["options"] = {**request["options"], "abstraction": "primitive"}
    expected = httpx.post(f"{scoring_server}/v1/hint", json=request).json()
    actions = DOMAINS["minigrid"].actions
    labels = browser.find_elements(By.CSS_SELECTOR, "#answer .bars .label")
    assert [e.get_attribute("textContent") for e in labels] == [
        a for a in actions if a in expected["distribution"]
    ]
    assert len(expected["distribution"]) > 1
    assert text_of(browser, "#answer .bars .label.chosen") == expected["action_name"]
    fills = browser.find_elements(By.CSS_SELECTOR, "#answer .bars .fill")
    for label, fill in zip(labels, fills, strict=True):
        width = re.search(r"width:\s*([\d.]+)%", fill.get_attribute("style") or "")
        assert width is not None
        p = expected["distribution"][label.get_attribute("textContent")]
        assert float(width[1]) == pytest.approx(100 * p, abs=0.01)
    assert f"{expected['confidence'] * 100:.1f}%" in text_of(browser, "#answer .meta")
    assert text_of(browser, "#answer .source") in ("model", "cache")
    prompt = httpx.post(f"{scoring_server}/v1/prompt", json=request).json()
    tokens = text_of(browser, "#prompt-meta dd[data-meta='tokens']")
    assert tokens == str(prompt["prompt_tokens"]) == str(len(prompt["prompt"].split()))


def test_many_answers_show_the_largest_bars_and_the_rest_in_one_line(
    scoring_server: str, browser: WebDriver
) -> None:
    open_lab(browser, scoring_server, key=None)
    Select(browser.find_element(By.ID, "domain")).select_by_value("dond")
    idle(browser)
    ask(browser)
    expected = httpx.post(
        f"{scoring_server}/v1/hint", json=page_request(DOMAINS["dond"].example)
    ).json()
    distribution: dict[str, float] = expected["distribution"]
    assert len(distribution) > 12  # the example's proposals within the counts, and the acts
    labels = browser.find_elements(By.CSS_SELECTOR, "#answer .bars .label")
    actions = DOMAINS["dond"].actions
    # Ties in the domain's action order, as the page breaks them.
    largest = sorted(distribution, key=lambda a: (-distribution[a], actions.index(a)))[:12]
    assert [e.get_attribute("textContent") for e in labels] == largest
    assert labels[0].get_attribute("textContent") == expected["action_name"]
    rest = 1 - sum(distribution[a] for a in largest)
    assert text_of(browser, "#answer .more-bars") == (
        f"… and {len(distribution) - 12} more, {rest * 100:.1f}% in all"
    )


def save_docs_screenshot(url: str, out: Path, key: str | None = None) -> None:
    """The screenshot in docs/prompt-lab.png: the Minigrid example asked, then compared.

    ``python -c 'from tests.e2e.test_ui_browser import save_docs_screenshot as s;
    from pathlib import Path; s("http://127.0.0.1:8000", Path("docs/prompt-lab.png"))'``
    """
    driver = start_chromium(Path(tempfile.mkdtemp(prefix="hintrl-chromium-")), 1500, 900)
    try:
        open_lab(driver, url, key)
        ask(driver)
        driver.find_element(By.ID, "compare").click()
        idle(driver)
        full_page_screenshot(driver, out)
    finally:
        driver.quit()
