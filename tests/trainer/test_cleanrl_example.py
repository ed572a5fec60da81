"""``examples/cleanrl_ppo.py``: CleanRL-style PPO through the Gymnasium wrapper learns
GoToObj with the oracle's hints, and faster than without them."""

from __future__ import annotations

from typing import Literal

import pytest

from examples.cleanrl_ppo import Args, main, success_rate, train

FRAMES = 16_384
"""16 rollouts of 8 envs × 128 steps. The success rate of the episodes that ended in the
second half was 0.80 to 0.99 with the oracle's hints and 0.37 to 0.66 without, over seeds
1 to 5; the gap was 0.33 at its smallest (docs/own-training-loop.md)."""


@pytest.mark.slow
@pytest.mark.usefixtures("one_torch_thread")
def test_ppo_learns_gotoobj_faster_with_the_oracles_hints() -> None:
    def second_half(hints: Literal["oracle", "none"], seed: int) -> float:
        episodes = train(Args(hints=hints, seed=seed, total_timesteps=FRAMES, log_every=0))
        assert len(episodes) > 100
        assert max(frames for frames, _ in episodes) <= FRAMES
        return success_rate(episodes, after=FRAMES // 2)

    hinted = [second_half("oracle", seed) for seed in (1, 2)]
    plain = [second_half("none", seed) for seed in (1, 2)]
    assert all(h > p for h, p in zip(hinted, plain, strict=True))
    assert sum(hinted) / 2 >= 0.7
    assert sum(hinted) / 2 >= sum(plain) / 2 + 0.2


def test_its_command_line_runs_a_rollout(capsys: pytest.CaptureFixture[str]) -> None:
    main(["--total-timesteps", "256", "--num-envs", "2", "--log-every", "1"])
    out = capsys.readouterr().out
    assert "frames     256" in out
    assert "episodes; success in the second half of the run" in out
