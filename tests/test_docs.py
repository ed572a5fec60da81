"""The README and the docs site: the README's commands are the ones the benchmark and CI run,
every page of docs/ is in the site, and the site builds with ``--strict`` (a broken link, a
missing page or a bad reference fails)."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
CI = ROOT / ".ci" / "run"
GENERATED = {"reference/cli.md": "docs/gen_cli_reference.py writes it at build time"}
"""Pages of the site that are not files in docs/, and what makes them."""

NOT_YET_WITHOUT_ISSUES = {
    "BENCHMARKS.md": "the note after its first-run sections names the targets by their issue",
}
"""Pages that still cite issue numbers, and why; every other page and the README must not."""


def readme_commands() -> list[str]:
    """The commands of the README's first code block, comments left out."""
    block = README.read_text().split("```bash\n", 1)[1].split("```", 1)[0]
    return [line for line in block.splitlines() if line and not line.startswith("#")]


def steps(command: str) -> list[list[str]]:
    """A command line's ``&&`` steps, each split as the shell would."""
    return [shlex.split(step) for step in command.split("&&")]


def ci_lines() -> list[list[str]]:
    """.ci/run's lines, split as the shell would, comments and blank lines left out."""
    text = CI.read_text().replace("\\\n", " ")  # continued lines joined
    lines = (shlex.split(line, comments=True) for line in text.splitlines())
    return [line for line in lines if line]


def test_the_readme_is_short() -> None:
    assert len(README.read_text().splitlines()) <= 150


def test_the_readme_s_main_job_is_the_one_the_first_run_benchmark_times() -> None:
    from benchmarks.first_run import MAIN_JOB

    main_job, _ = readme_commands()
    venv, install, train = steps(main_job)
    assert venv == ["python3", "-m", "venv", ".venv"]
    assert install == [".venv/bin/pip", "install", "-e", ".[server,llm,trainer]"]
    assert train[0] == ".venv/bin/rl-trainer"
    assert train[1:] == MAIN_JOB


def test_the_readme_s_test_commands_are_the_ones_ci_runs() -> None:
    _, tests = readme_commands()
    venv, install, pytest_run = steps(tests)
    assert venv == ["python3", "-m", "venv", ".venv"]
    assert install == [".venv/bin/pip", "install", "-e", ".[dev]"]
    # CI installs the same extra into its own fresh environment, then runs the same pytest.
    installs = [line for line in ci_lines() if line[:4] == ["python", "-m", "pip", "install"]]
    assert [line[-1] for line in installs if "-e" in line] == [".[dev]"]
    runs = [line for line in ci_lines() if line[0] == "pytest"]
    assert pytest_run == [".venv/bin/pytest"]
    assert runs[0] == ["pytest"], "CI's first test run is the README's test command"
    # The README names the slow tests' command, and CI runs it after the default run.
    slow = re.search(r"`(\.venv/bin/pytest -m slow)`", README.read_text())
    assert slow, "the README names the command that runs the slow tests"
    assert runs[1:] == [["pytest", "-m", "slow"]]
    assert shlex.split(slow.group(1))[1:] == runs[1][1:]


def test_the_default_run_leaves_the_slow_tests_out() -> None:
    import tomllib

    options = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]
    assert shlex.split(options["ini_options"]["addopts"])[-2:] == ["-m", "not slow"]


def nav_pages(nav: list[Any]) -> list[str]:
    pages: list[str] = []
    for entry in nav:
        value = next(iter(entry.values())) if isinstance(entry, dict) else entry
        pages += nav_pages(value) if isinstance(value, list) else [value]
    return pages


def site() -> dict[str, Any]:
    # mkdocs.yml holds no Python tags, so the safe loader reads it.
    config: dict[str, Any] = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    return config


def test_every_page_of_docs_is_in_the_site_s_nav() -> None:
    nav = nav_pages(site()["nav"])
    assert len(nav) == len(set(nav)), "a page is in the nav twice"
    on_disk = {str(p.relative_to(DOCS)) for p in DOCS.rglob("*.md")}
    assert on_disk - set(nav) == set(), "pages of docs/ missing from mkdocs.yml's nav"
    assert set(nav) - on_disk == set(GENERATED), "nav entries with no page"


def test_no_page_and_not_the_readme_cites_an_issue() -> None:
    issue = re.compile(r"\bissues? #?\d+", re.IGNORECASE)
    site = [README, ROOT / "BENCHMARKS.md", ROOT / "RELIABILITY.md", *DOCS.rglob("*.md")]
    pages = [p for p in site if p.name not in NOT_YET_WITHOUT_ISSUES]
    citing = [str(p.relative_to(ROOT)) for p in pages if issue.search(p.read_text())]
    assert citing == []


def test_the_cli_reference_documents_every_flag_once() -> None:
    from hint_server.settings import Settings
    from rl_trainer.evaluation.cli import EvalArgs
    from rl_trainer.train import TrainArgs

    done = subprocess.run(
        [sys.executable, str(DOCS / "gen_cli_reference.py")],
        capture_output=True,
        text=True,
        check=False,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    # "## `rl-trainer train`" and what follows it, by command
    sections = {s.split("`", 1)[0]: s for s in done.stdout.split("\n## `")[1:]}
    commands: list[tuple[str, list[str]]] = [
        ("rl-trainer train", list(TrainArgs.__dataclass_fields__)),
        ("hint-eval", list(EvalArgs.__dataclass_fields__)),
        ("hint-server", list(Settings.model_fields)),
    ]
    for command, names in commands:
        for name in names:
            flag = "--" + name.replace("_", "-")
            bullets = re.findall(rf"^- \*\*`{re.escape(flag)}[ `/]", sections[command], re.M)
            assert len(bullets) == 1, f"{command} {flag}: {len(bullets)} entries"
    # Each flag's text is its docstring, not a copy kept by hand.
    assert "k: a hint is asked for at every k-th step of an episode" in sections["rl-trainer train"]
    assert "`HINT_CACHE_URL`" in sections["hint-server"]


@pytest.mark.slow
def test_the_site_builds_strictly(tmp_path: Path) -> None:
    env = os.environ | {"NO_MKDOCS_2_WARNING": "1", "DISABLE_MKDOCS_2_WARNING": "true"}
    command = [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path)]
    done = subprocess.run(command, capture_output=True, text=True, check=False, cwd=ROOT, env=env)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    cli = (tmp_path / "reference" / "cli" / "index.html").read_text()
    assert "--hint-every" in cli
    assert "HINT_CACHE_URL" in cli
    api = (tmp_path / "reference" / "api" / "index.html").read_text()
    for name in [
        "HintVectorObservation",
        "HintObservation",
        "HintClient",
        "TrainerDomain",
        "ServerDomain",
        "Settings",
    ]:
        assert f'id="{name}' in api or f"{name}</code>" in api, name
    benchmarks = (tmp_path / "benchmarks" / "index.html").read_text()
    assert "--8&lt;--" not in benchmarks  # included, not quoted
    assert "first_run.py" in benchmarks
