"""Every committed run is still the finished run of its sweep config: a new setting, or a
changed default, must not turn committed results into "other settings" that a resumed sweep
refuses (or, worse, that a sweep without --resume would train over)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from rl_trainer.running.checkpoints import OtherSettings
from rl_trainer.running.settings import finished_run, run_config, run_dir_for
from rl_trainer.running.sweep import load_runs

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = sorted(
    path
    for path in (ROOT / "configs").glob("*.yaml")
    if (ROOT / str(yaml.safe_load(path.read_text()).get("out", "-"))).is_dir()
)


def test_the_committed_results_have_configs() -> None:
    assert len(CONFIGS) >= 10


@pytest.mark.slow  # some 400 runs' settings resolved and compared: 20-40 s
@pytest.mark.parametrize("config", CONFIGS, ids=lambda p: p.name)
def test_each_committed_run_is_its_configs_finished_run(
    config: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(ROOT)  # the configs' out folders are relative to the repository
    runs, _ = load_runs(config.relative_to(ROOT))
    for args, seed in runs:
        try:
            finished_run(run_dir_for(args, seed), run_config(args, seed))
        except OtherSettings as exc:
            pytest.fail(f"{config.name}: {exc}")
