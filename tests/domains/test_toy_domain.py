"""A fourth domain from a package of its own (``tests/domains/toy``, the ``walk``), installed
as a distribution that registers its three entry points (a ``*.dist-info`` on ``sys.path``)
and with no file of hintrl edited: the conformance suites run over it, the mock answers it,
and a short training run with hints from a local server works, its option on the CLI."""

from __future__ import annotations

import ast
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from hintrl_schemas import DOMAINS
from rl_trainer.domains import domain_names

pytestmark = pytest.mark.slow

ROOT = Path(__file__).parents[2]
SUITES = ("tests/domains/test_conformance.py", "tests/domains/test_trainer_conformance.py")
ENTRY_POINTS = """\
[hintrl.domains.schemas]
walk = tests.domains.toy.schemas:SPEC

[hintrl.domains.server]
walk = tests.domains.toy.server:DOMAIN

[hintrl.domains.trainer]
walk = tests.domains.toy.trainer:DOMAIN
"""


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """The environment of a process that has the walk's distribution on its path."""
    site = tmp_path_factory.mktemp("site")
    info = site / "hintrl_walk-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: hintrl-walk\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(ENTRY_POINTS)
    path = [str(site), str(ROOT), os.environ.get("PYTHONPATH", "")]
    return os.environ | {"PYTHONPATH": os.pathsep.join(p for p in path if p)}


def python(env: dict[str, str], *args: str, timeout: float = 600) -> str:
    result = subprocess.run(
        [sys.executable, *args], env=env, cwd=ROOT, capture_output=True, text=True, timeout=timeout
    )
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    return result.stdout


def test_this_process_does_not_have_it() -> None:
    assert "walk" not in DOMAINS
    assert "walk" not in domain_names()


def test_the_conformance_suites_run_every_test_over_it(installed: dict[str, str]) -> None:
    out = python(installed, "-m", "pytest", "-v", "-p", "no:cacheprovider", "-k", "walk", *SUITES)
    ran = set(re.findall(r"::(test_\w+)\[[^\]]*walk[^\]]*\] PASSED", out))
    defined = {
        node.name
        for suite in SUITES
        for node in ast.parse((ROOT / suite).read_text()).body
        if isinstance(node, ast.FunctionDef) and node.name.startswith("test_")
    }
    assert ran == defined


def test_the_mock_answers_it(installed: dict[str, str]) -> None:
    script = """
import json
from fastapi.testclient import TestClient
from hint_server.app import create_app
from hint_server.settings import Settings
from tests.domains.toy.schemas import EXAMPLE
with TestClient(create_app(Settings())) as client:
    print(json.dumps(client.post("/v1/hints", json={"requests": [EXAMPLE]}).json()))
"""
    [hint] = json.loads(python(installed | {"HINT_BACKEND": "mock"}, "-c", script))["hints"]
    assert hint["available"]
    assert (hint["action_name"], hint["source"]) == ("right", "mock")  # the goal is right


def test_a_short_training_run_with_its_hints_and_its_option(
    installed: dict[str, str], tmp_path: Path
) -> None:
    python(
        installed,
        "-c",
        "import sys; from rl_trainer.cli import main; sys.argv[0] = 'rl-trainer'; main()",
        *("train", "--domain", "walk", "--hints", "llm", "--backend", "mock"),
        *("--frames", "256", "--n-envs", "2", "--walk-limit", "6", "--torch-threads", "1"),
        *("--out", str(tmp_path), "--no-progress", "--no-plot"),
    )
    [summary_path] = tmp_path.rglob("summary.json")
    summary = json.loads(summary_path.read_text())
    config = json.loads((summary_path.parent / "config.json").read_text())
    assert (summary["domain"], summary["env"], summary["frames"]) == ("walk", "Walk-v0", 256)
    assert config["walk_limit"] == 6
    assert summary["client"]["hints"] > 0
    assert summary["client"]["sources"].get("mock", 0) > 0
    assert summary["episodes"] > 0
