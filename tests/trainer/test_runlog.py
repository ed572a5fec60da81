from __future__ import annotations

from pathlib import Path

import pytest

from rl_trainer.running.runlog import (
    Episode,
    EpisodeLog,
    frames_to_success,
    read_episodes,
    summarize,
)


def episodes(successes: list[bool]) -> list[Episode]:
    return [Episode((i + 1) * 10, float(s), 5, s, None, None) for i, s in enumerate(successes)]


def test_frames_to_threshold_are_where_the_rolling_success_first_reaches_it() -> None:
    # 100 failures, then only successes: the last 100 episodes' success passes 25% at
    # episode 125, 50% at 150, 75% at 175 and 90% at 190.
    summary = summarize(episodes([False] * 100 + [True] * 100))
    assert summary["frames_to_success"] == {"25": 1250, "50": 1500, "75": 1750, "90": 1900}
    assert summary["final_success"] == 1.0


def test_thresholds_wait_for_a_full_window() -> None:
    # Early luck (5 of the first 10) crosses 50% over a short window, but not over 100.
    summary = summarize(episodes([True] * 5 + [False] * 145))
    assert summary["frames_to_success"]["50"] is None
    assert summary["frames_to_success"]["25"] is None


def test_thresholds_never_reached_are_null() -> None:
    summary = summarize(episodes([False] * 100 + [True, False, False, False] * 30))
    assert summary["frames_to_success"]["25"] is not None
    assert summary["frames_to_success"]["50"] is None
    assert summary["final_success"] == pytest.approx(0.25)
    assert summary["reached_by_first_window"] == []


def test_a_threshold_reached_by_the_first_window_is_a_floor_not_a_figure() -> None:
    """Its frame would be when the run finished 100 episodes, whatever it learnt."""
    summary = summarize(episodes([True, False, False, False] * 30))
    assert summary["frames_to_success"]["25"] is None
    assert summary["reached_by_first_window"] == ["25"]
    values, floors = frames_to_success([summary, summary], "25")
    assert (values, floors) == ([], 2)


def test_too_few_episodes_give_no_success_figures() -> None:
    summary = summarize(episodes([True] * 5))
    assert summary["final_success"] is None
    assert summary["frames_to_success"]["25"] is None


def test_the_log_round_trips_through_its_csv(tmp_path: Path) -> None:
    log = EpisodeLog(tmp_path / "episodes.csv")
    log.on_step(
        80,
        [
            {
                "episode": {"r": 0.9, "l": 12},
                "is_success": True,
                "hint_episode": {"available": 0.5, "followed": None},
            },
            {},
        ],
    )
    log.close()
    assert read_episodes(tmp_path / "episodes.csv") == [Episode(80, 0.9, 12, True, 0.5, None)]


def test_success_is_the_envs_is_success_not_the_sign_of_the_return(tmp_path: Path) -> None:
    log = EpisodeLog(tmp_path / "episodes.csv")
    log.on_step(10, [{"episode": {"r": 1.0, "l": 3}, "is_success": False}])  # e.g. a draw bonus
    log.on_step(20, [{"episode": {"r": -0.5, "l": 3}, "is_success": True}])
    log.on_step(30, [{"episode": {"r": 0.5, "l": 3}}])  # an env that says nothing: no success
    log.close()
    assert [e.success for e in log.episodes] == [False, True, False]
