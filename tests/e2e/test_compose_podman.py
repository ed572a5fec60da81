"""``docker-compose.yml`` brought up for real, with podman: the images built from
docker/Dockerfile on the debootstrapped base, Redis from Debian's redis-server
(``docker/podman/base.sh``), then one short training run through the server and Redis, a
``curl``-style ``POST /v1/hint`` from the host, and ``down``.

It runs where podman, podman-compose and the base images are (docs/deployment.md, "With
podman"), and skips, saying what is missing, elsewhere. The server uses the mock backend and
the trainer a short sweep, so that what it checks is the wiring, not the model.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
import yaml

from tests.e2e.test_compose_without_docker import SHORT_CONFIG
from tests.helpers import free_port
from tests.processes import wait_until

ROOT = Path(__file__).resolve().parents[2]
PODMAN_DIR = ROOT / "docker" / "podman"
IMAGES = ("localhost/hintrl-base:bookworm", "localhost/hintrl-redis:bookworm")
BUILD_TIMEOUT_S = 3600  # a first build installs every dependency; later ones reuse layers


def missing() -> str | None:
    """What this machine lacks for the test, or None."""
    if shutil.which("podman") is None:
        return "podman is not installed (apt-get install podman buildah debootstrap runc)"
    if shutil.which("podman-compose") is None:
        return "podman-compose is not on PATH (pip install podman-compose)"
    for image in IMAGES:
        if subprocess.run(["podman", "image", "exists", image], check=False).returncode != 0:
            return f"{image} is not built (bash docker/podman/base.sh)"
    return None


pytestmark = pytest.mark.skipif(missing() is not None, reason=str(missing()))


class Compose:
    """podman-compose on docker-compose.yml with the podman override and the test's own."""

    def __init__(self, project: str, override: Path, env: dict[str, str]) -> None:
        self.project = project
        files = [ROOT / "docker-compose.yml", PODMAN_DIR / "compose.podman.yml", override]
        self.head = ["podman-compose", "-p", project]
        for file in files:
            self.head += ["-f", str(file)]
        self.env = os.environ | env

    def __call__(self, *args: str, timeout: float = 600) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [*self.head, *args],
            cwd=ROOT,
            env=self.env,
            capture_output=True,
            text=True,
            timeout=timeout,
            check=False,
        )

    def container(self, service: str) -> str:
        return f"{self.project}_{service}_1"


def podman(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["podman", *args], capture_output=True, text=True, check=False)


@pytest.fixture
def compose(tmp_path: Path) -> Iterator[tuple[Compose, int]]:
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    sweep.chmod(0o755)  # the trainer's image runs as uid 10001
    (sweep / "short.yaml").write_text(yaml.safe_dump(SHORT_CONFIG))
    (sweep / "short.yaml").chmod(0o644)
    override = tmp_path / "compose.test.yml"
    override.write_text(
        yaml.safe_dump({"services": {"trainer": {"volumes": [f"{sweep}:/app/test:ro"]}}})
    )
    port = free_port()
    env = {
        "HINTRL_PORT": str(port),
        "HINT_BACKEND": "mock",
        "TRAINER_CONFIG": "/app/test/short.yaml",
    }
    runner = Compose(f"hintrl-test-{port}", override, env)
    try:
        yield runner, port
    finally:
        runner("down", "-v", timeout=300)


def test_compose_up_trains_through_the_server_and_redis_then_answers_curl(
    compose: tuple[Compose, int],
) -> None:
    runner, port = compose
    built = runner("build", timeout=BUILD_TIMEOUT_S)
    assert built.returncode == 0, built.stdout[-3000:] + built.stderr[-3000:]
    up = runner("up", "-d")
    assert up.returncode == 0, up.stdout[-3000:] + up.stderr[-3000:]

    # The trainer runs its sweep once the server is healthy, then exits.
    waited = podman("wait", runner.container("trainer"))
    logs = podman("logs", runner.container("trainer"))
    assert waited.stdout.strip() == "0", logs.stdout[-3000:] + logs.stderr[-3000:]

    volume = podman("volume", "inspect", f"{runner.project}_runs", "--format", "{{.Mountpoint}}")
    summaries = list(Path(volume.stdout.strip()).rglob("summary.json"))
    assert len(summaries) == 1, summaries
    ledger = json.loads(summaries[0].read_text())["ledger"]
    assert ledger["hints"] > 0
    assert ledger["answers"]["neutral"] < ledger["hints"], ledger  # the server answered

    # The server cached those answers in the redis service.
    keys = podman("exec", runner.container("redis"), "redis-cli", "dbsize")
    assert int(keys.stdout.strip()) > 0, keys.stdout + keys.stderr

    # And the host reaches the published port, as the README's curl does.
    url = f"http://127.0.0.1:{port}"

    def ready() -> bool:
        try:
            return httpx.get(f"{url}/readyz").status_code == 200
        except httpx.HTTPError:
            return False

    wait_until(ready, 60, "the published port answers /readyz")
    body = (ROOT / "examples" / "minigrid_hint.json").read_bytes()
    hint = httpx.post(f"{url}/v1/hint", content=body, headers={"content-type": "application/json"})
    assert hint.status_code == 200
    assert hint.json()["source"] in ("mock", "cache")
    assert hint.json()["available"] is True
