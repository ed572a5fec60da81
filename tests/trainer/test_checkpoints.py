"""Checkpoints (rl_trainer.running.checkpoints): the atomic write, keeping the last two, the
interval, the episode log's truncation, and save/load round trips of every algorithm's
state and of the run's counters. The SIGKILL tests of real runs are tests/e2e/test_resume.py."""

from __future__ import annotations

import io
import json
import random
from collections import Counter
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.policies import MultiInputActorCriticPolicy
from stable_baselines3.common.torch_layers import CombinedExtractor
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

from hintrl_schemas.domains.minigrid import ACTIONS
from rl_trainer.algos.hint_use import KickstartSchedule, kickstart_class, prior_policy_class
from rl_trainer.algos.masked_dqn import DQNConfig, MaskedDQN
from rl_trainer.algos.reinforce import Reinforce, ReinforceConfig
from rl_trainer.core.client import ClientStats
from rl_trainer.core.hint_sources import HintQuery, NoisyOracleHints
from rl_trainer.core.schedule import HintSchedule, ScheduleConfig
from rl_trainer.core.wrappers import HintObservation
from rl_trainer.domains import get_domain
from rl_trainer.domains.tictactoe.env import TicTacToeEnv
from rl_trainer.running import checkpoints
from rl_trainer.running.atomic import save_atomically
from rl_trainer.running.checkpoints import Checkpoint, CheckpointClock
from rl_trainer.running.runlog import Episode, EpisodeLog, read_episodes
from rl_trainer.train import TrainArgs
from tests.trainer.test_hint_use import HintedToy, K
from tests.trainer.toy_env import ToyGrid

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def small(frames: int, **changes: Any) -> Checkpoint:
    defaults: dict[str, Any] = {"episodes": 0, "model": {"w": torch.zeros(2)}}
    return Checkpoint(**(defaults | changes), frames=frames)


# Files --------------------------------------------------------------------------------------


def test_an_atomic_write_that_fails_leaves_the_old_file_and_no_temp(tmp_path: Path) -> None:
    path = tmp_path / "frame-000000000001.ckpt"
    path.write_text("old")

    def fails(tmp: Path) -> None:
        tmp.write_text("half of the n")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        save_atomically(path, fails)
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == [path.name]


def test_the_last_two_are_kept_and_a_killed_writes_temp_is_neither_latest_nor_kept(
    tmp_path: Path,
) -> None:
    for frames in (1_000, 2_000, 3_000, 10_000):
        checkpoints.save(tmp_path, small(frames))
    left_by_a_kill = tmp_path / ".frame-000000020000.ckpt.abc.tmp"
    left_by_a_kill.mkdir()
    (left_by_a_kill / "frame-000000020000.ckpt").write_bytes(b"half")
    # 10,000 sorts after 3,000 by number, not by name's digits alone
    assert checkpoints.latest(tmp_path) == checkpoints.path_for(tmp_path, 10_000)
    assert [p.name for p in checkpoints.all_checkpoints(tmp_path)] == [
        "frame-000000003000.ckpt",
        "frame-000000010000.ckpt",
    ]
    checkpoints.prune(tmp_path)
    assert not left_by_a_kill.exists()


def test_a_damaged_newest_checkpoint_falls_back_to_the_one_before(tmp_path: Path) -> None:
    checkpoints.save(tmp_path, small(1_000))
    checkpoints.save(tmp_path, small(2_000))
    checkpoints.path_for(tmp_path, 2_000).write_bytes(b"not a checkpoint")
    found = checkpoints.newest_loadable(tmp_path)
    assert found is not None
    assert found[0].frames == 1_000


def test_a_checkpoint_round_trips_through_its_file(tmp_path: Path) -> None:
    saved = small(4_096, episodes=7, parts={"hints": {"n": Counter(a=2)}}, resumed_from=[2_048])
    loaded = checkpoints.load(checkpoints.save(tmp_path, saved))
    assert (loaded.frames, loaded.episodes, loaded.resumed_from) == (4_096, 7, [2_048])
    assert loaded.parts == {"hints": {"n": Counter(a=2)}}
    assert torch.equal(loaded.model["w"], torch.zeros(2))


# The interval -------------------------------------------------------------------------------


def test_the_default_interval_follows_the_budget() -> None:
    assert checkpoints.default_every(99_999) is None
    assert checkpoints.default_every(100_000) == 5_000  # 5%
    assert checkpoints.default_every(400_000) == 20_000
    assert checkpoints.default_every(10_000_000) == 50_000  # at most 50,000
    assert checkpoints.every_for(None, 200_000) == 10_000
    assert checkpoints.every_for(0, 10_000_000) is None
    assert checkpoints.every_for(2_000, 10_000) == 2_000
    with pytest.raises(ValueError, match="at least 0"):
        checkpoints.every_for(-1, 10_000)


@pytest.mark.parametrize(
    ("step", "every"), [(512, 2_000), (512, 2_048), (32, 1_000), (3_000, 1_000)]
)
def test_checkpoints_come_before_every_frames_have_passed(step: int, every: int) -> None:
    clock = CheckpointClock(every)
    saved = [0]
    for frames in range(0, 40 * step + 1, step):
        if clock.due(frames):
            clock.saved(frames)
            saved.append(frames)
    gaps = np.diff(saved)
    assert (gaps <= max(every, step)).all()  # a kill loses fewer than `every` frames
    assert (gaps > every - step).all() or step > every  # and not more often than needed


def test_a_resumed_clock_counts_from_its_checkpoint() -> None:
    clock = CheckpointClock(2_048, start=4_096)
    assert not clock.due(4_096)  # the resumed run's first boundary is the checkpoint's
    assert not clock.due(4_608)
    assert [clock.due(f) for f in (5_120, 5_632, 6_144)] == [False, False, True]


# The episode log ----------------------------------------------------------------------------


def ended(frames: int, ret: float) -> list[dict[str, Any]]:
    return [{"episode": {"r": ret, "l": 3}, "is_success": ret > 0}]


def test_a_resumed_log_keeps_the_checkpointed_episodes_and_drops_the_rest(
    tmp_path: Path,
) -> None:
    path = tmp_path / "episodes.csv"
    log = EpisodeLog(path)
    for frames in (10, 20, 30, 40):
        log.on_step(frames, ended(frames, 1.0))
    log.flush()  # the checkpoint at frame 20 counted 2 episodes; then the kill
    log.close()
    with path.open("a") as f:
        f.write("50,1.0,3,Tr")  # a row cut off by the kill
    resumed = EpisodeLog(path, keep=2)
    assert [e.frames for e in resumed.episodes] == [10, 20]
    resumed.on_step(25, ended(25, 0.0))
    resumed.close()
    assert [e.frames for e in read_episodes(path)] == [10, 20, 25]
    assert read_episodes(path)[-1] == Episode(25, 0.0, 3, False, None, None)


def test_a_log_with_fewer_episodes_than_its_checkpoint_is_not_resumed(tmp_path: Path) -> None:
    path = tmp_path / "episodes.csv"
    log = EpisodeLog(path)
    log.on_step(10, ended(10, 1.0))
    log.close()
    with pytest.raises(ValueError, match="fewer than 2"):
        EpisodeLog(path, keep=2)


def test_resumable_refuses_other_settings_and_a_short_log(tmp_path: Path) -> None:
    config = {"frames": 10_000, "algo": "ppo", "progress": True, "api_key": "secret"}
    assert checkpoints.resumable(tmp_path, config)[1].endswith("starting afresh")
    log = EpisodeLog(tmp_path / "episodes.csv")
    log.on_step(10, ended(10, 1.0))
    log.close()
    saved = small(512, episodes=1, config=checkpoints.saved_config(config))
    assert "api_key" not in saved.config  # a checkpoint keeps no secret
    checkpoints.save(tmp_path / checkpoints.FOLDER, saved)
    found, line = checkpoints.resumable(tmp_path, config | {"progress": False})
    assert found is not None
    assert line.endswith("(frame 512)")
    with pytest.raises(
        checkpoints.OtherSettings, match=r"other settings \(frames 10000, now 20000"
    ):
        checkpoints.resumable(tmp_path, config | {"frames": 20_000})
    checkpoints.save(tmp_path / checkpoints.FOLDER, replace(saved, frames=1_024, episodes=5))
    found, line = checkpoints.resumable(tmp_path, config)
    assert found is None
    assert "has 1 episodes" in line


def test_a_run_saved_before_a_setting_existed_ran_at_its_default_or_as_recorded() -> None:
    from rl_trainer.running.settings import default_settings

    defaults = default_settings()
    before = {"frames": 10_000, "algo": "ppo"}  # a config from before --student
    now = before | {"student": False, "student_min_confidence": None}
    assert checkpoints.differences(before, now, defaults) == []
    assert checkpoints.differences(before, now | {"student": True}, defaults) == ["student"]
    assert checkpoints.differences(now, before | {"student_min_confidence": 0.8}, defaults) == [
        "student_min_confidence"
    ]
    # The evaluation at matched frames leaves training as it is: a run without one is the
    # same run.
    assert checkpoints.differences(before, before | {"eval_every": 10, "eval_episodes": 4}) == []
    # A setting that no longer exists cannot be honoured either way: it is not compared.
    assert checkpoints.differences(before | {"withheld_episodes": 100}, before, defaults) == []


def test_a_prior_decay_saved_before_its_unit_existed_counted_hinted_steps() -> None:
    """--prior-decay-unit came with frames as its default; the runs before it counted hinted
    steps, so only a config that says so is their run, and only where the prior decays."""
    from rl_trainer.running.settings import default_settings

    defaults = default_settings()
    # A committed hint_use_grid run's settings, saved before the unit existed.
    decayed = {"frames": 10_000, "hints": "oracle", "hint_use": "prior", "prior_decay": 0.1}
    frames, hinted = {"prior_decay_unit": "frames"}, {"prior_decay_unit": "hinted"}
    assert checkpoints.differences(decayed, decayed | frames, defaults) == ["prior_decay_unit"]
    assert checkpoints.differences(decayed, decayed | hinted, defaults) == []
    # Where the prior does not decay the unit changes nothing: no decay, no hints (a
    # config's shared decay reaches its baseline too), or another hint use.
    for plain in (
        decayed | {"prior_decay": 0.0},
        decayed | {"hints": "none"},
        decayed | {"hint_use": "kickstart"},
    ):
        assert checkpoints.differences(plain, plain | frames, defaults) == []
        assert checkpoints.differences(plain | hinted, plain | frames, defaults) == []


# Round trips --------------------------------------------------------------------------------


def through_a_file(state: Any) -> Any:
    """``state`` as a checkpoint's file gives it back (torch.save, torch.load)."""
    buffer = io.BytesIO()
    torch.save(state, buffer)
    buffer.seek(0)
    return torch.load(buffer, weights_only=False)


def test_rng_states_round_trip() -> None:
    state = through_a_file(checkpoints.rng_state())
    expected = (random.random(), np.random.rand(), torch.rand(1).item())
    checkpoints.set_rng_state(state)
    assert (random.random(), np.random.rand(), torch.rand(1).item()) == expected


def tictactoe(n: int = 2) -> VecMonitor:
    venv = DummyVecEnv([lambda: TicTacToeEnv("random")] * n)
    venv.seed(0)
    return VecMonitor(venv)


def test_the_masked_dqn_round_trips_its_networks_buffer_counters_and_rng() -> None:
    config = DQNConfig(learning_starts=32, batch_size=16, target_update_every=64)
    agent = MaskedDQN(tictactoe(), seed=0, config=config).learn(300)
    fresh = MaskedDQN(tictactoe(), seed=1, config=config)
    fresh.load_state_dict(through_a_file(agent.state_dict()))
    for net, other in ((agent.q, fresh.q), (agent.target, fresh.target)):
        for a, b in zip(net.parameters(), other.parameters(), strict=True):
            assert torch.equal(a, b)
    assert len(fresh.buffer) == len(agent.buffer) == 300
    assert np.array_equal(fresh.buffer.obs[:300], agent.buffer.obs[:300])
    assert fresh.buffer.pos == agent.buffer.pos
    counters = ("num_timesteps", "updates", "last_target_copy")
    assert [getattr(fresh, c) for c in counters] == [getattr(agent, c) for c in counters]
    assert fresh.epsilon(1_000) == agent.epsilon(1_000)
    assert fresh.rng.random() == agent.rng.random()
    adam = fresh.optimizer.state_dict()["state"][0]["exp_avg"]
    assert torch.equal(adam, agent.optimizer.state_dict()["state"][0]["exp_avg"])


def test_reinforce_round_trips_its_model_optimizer_and_counters() -> None:
    features = get_domain("tictactoe").features_extractor()
    config = ReinforceConfig(n_steps=16)
    agent = Reinforce(tictactoe(), seed=0, features_extractor=features, config=config, masked=True)
    boundaries: list[int] = []
    agent.learn(96, on_checkpoint=boundaries.append)
    assert boundaries == [32, 64, 96]  # after each update of 16 steps × 2 envs
    fresh = Reinforce(tictactoe(), seed=1, features_extractor=features, config=config, masked=True)
    fresh.load_state_dict(through_a_file(agent.state_dict()))
    for a, b in zip(agent.model.parameters(), fresh.model.parameters(), strict=True):
        assert torch.equal(a, b)
    assert (fresh.num_timesteps, fresh.updates) == (96, 3)
    assert fresh.optimizer.state_dict()["state"][0]["step"] == 3


def same_sb3_state(a: Any, b: Any) -> None:
    for x, y in zip(a.policy.parameters(), b.policy.parameters(), strict=True):
        assert torch.equal(x, y)
    ours, theirs = a.policy.optimizer.state_dict(), b.policy.optimizer.state_dict()
    assert ours["state"].keys() == theirs["state"].keys()
    for k in ours["state"]:
        assert torch.equal(ours["state"][k]["exp_avg"], theirs["state"][k]["exp_avg"])
    assert a.num_timesteps == b.num_timesteps
    assert a._n_updates == b._n_updates


def kickstarted_prior_ppo() -> Any:
    """A PPO with both factory-made classes (the kickstart algorithm and the prior policy),
    made afresh as a new process would make them."""
    policy_kwargs = {"features_extractor_class": CombinedExtractor, "n_actions": K, "follow": 0.5}
    return kickstart_class(PPO)(
        prior_policy_class(MultiInputActorCriticPolicy),
        VecMonitor(DummyVecEnv([HintedToy] * 2)),
        n_steps=32,
        batch_size=32,
        policy_kwargs=policy_kwargs,
        kickstart=KickstartSchedule(weight=2.0, decay=0.5),
        n_hint_actions=K,
        seed=0,
    )


def test_a_kickstarted_prior_ppo_resumes_with_its_optimizer_and_kickstart_weight() -> None:
    model = kickstarted_prior_ppo()
    model.learn(128)  # 2 of a budget of 256 frames' rollouts: the weight has decayed
    state, replay = checkpoints.model_state(model)
    assert replay is None  # on-policy: nothing but the model
    fresh = kickstarted_prior_ppo()
    loaded = checkpoints.restored_model(fresh, Checkpoint(128, 0, through_a_file(state)), fresh.env)
    same_sb3_state(model, loaded)
    assert loaded.kickstart_weight == model.kickstart_weight < 2.0
    loaded.learn(256 - 128, reset_num_timesteps=False)
    assert loaded.num_timesteps == 256
    assert loaded._total_timesteps == 256  # the weight decays over the whole budget


def test_an_sb3_dqn_resumes_with_its_replay_buffer_and_exploration() -> None:
    def dqn() -> DQN:
        venv = VecMonitor(DummyVecEnv([HintedToy] * 2))
        return DQN("MultiInputPolicy", venv, learning_starts=32, buffer_size=1_000, seed=0)

    model = dqn()
    model.learn(200)
    state, replay = checkpoints.model_state(model)
    assert replay is not None
    fresh = dqn()
    loaded = checkpoints.restored_model(fresh, Checkpoint(200, 0, state, replay), fresh.env)
    same_sb3_state(model, loaded)
    assert loaded.replay_buffer is not None
    assert model.replay_buffer is not None
    assert loaded.replay_buffer.pos == model.replay_buffer.pos == 100  # 2 envs a step
    assert np.array_equal(loaded.replay_buffer.rewards, model.replay_buffer.rewards)
    assert loaded.exploration_rate == model.exploration_rate
    assert loaded._last_obs is None  # the envs are reset: a fresh episode each


def test_the_runs_counters_round_trip() -> None:
    schedule = HintSchedule(ScheduleConfig(kind="progress", every=2, probability=0.5), 7, seed=3)
    for success in (True, False, True):
        schedule.episode_ended(success)
    for _ in range(5):
        schedule.due(np.zeros(4, dtype=np.int64), dict)
    other = HintSchedule(ScheduleConfig(kind="progress", every=2, probability=0.5), 7, seed=9)
    other.load_state_dict(through_a_file(schedule.state_dict()))
    assert other.summary() == schedule.summary()
    assert other.success_rate() == schedule.success_rate()
    assert other.due(np.zeros(4, dtype=np.int64), dict) == schedule.due(
        np.zeros(4, dtype=np.int64), dict
    )

    stats = ClientStats(calls=3, near_hits=2, latency_ms=[1.0, 2.5])
    stats.sources["cache"] += 4
    stats.failures["timeout"] += 1
    restored = ClientStats()
    restored.load_state_dict(through_a_file(stats.state_dict()))
    assert restored == stats
    assert restored.sources is not stats.sources  # a copy: the next counts are its own
    assert restored.cache_hit_rate == 1.0


def test_the_hint_wrappers_counts_and_its_sources_rng_round_trip() -> None:
    def wrapped(seed: int) -> HintObservation:
        venv = DummyVecEnv([ToyGrid] * 2)
        venv.seed(0)
        schedule = HintSchedule(ScheduleConfig(every=2, probability=0.7), len(ACTIONS), seed)
        return HintObservation(
            venv, NoisyOracleHints(ACTIONS, 0.5, seed), hint_every=2, schedule=schedule
        )

    ran = wrapped(seed=0)
    ran.reset()
    for _ in range(9):
        ran.step(np.zeros(2, dtype=np.int64))
    ran.unavailable["timeout"] += 3
    resumed = wrapped(seed=1)
    resumed.load_state_dict(through_a_file(ran.state_dict()))
    assert isinstance(resumed.provider, NoisyOracleHints)
    assert isinstance(ran.provider, NoisyOracleHints)
    resumed.provider.load_state_dict(through_a_file(ran.provider.state_dict()))
    assert resumed.unavailable == ran.unavailable
    assert resumed.quality.summary(ACTIONS) == ran.quality.summary(ACTIONS) is not None
    assert resumed.schedule.summary() == ran.schedule.summary()
    assert resumed.schedule.summary()["asked"] > 0
    # the noise and the schedule's draws go on as the killed run's would have
    queries = [HintQuery(0, "minigrid", {}, "go", (), oracle_action=2)] * 20
    assert resumed.provider.hints(queries) == ran.provider.hints(queries)


# A run --------------------------------------------------------------------------------------


def test_resume_without_a_checkpoint_starts_afresh_and_says_so(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from rl_trainer.running.run import run_one

    args = TrainArgs(
        domain="tictactoe", frames=1_024, n_envs=2, out=tmp_path, progress=False, plot=False
    )
    result = run_one(replace(args, resume=True, checkpoint_every=256), 0, None)
    assert "no checkpoint" in capsys.readouterr().err
    assert result.summary["resumed_from"] == []
    # Finished, it keeps no checkpoints: a finished run resumes as finished.
    assert not (result.run_dir / checkpoints.FOLDER).exists()


def test_a_run_starting_afresh_sets_the_earlier_checkpoints_aside(tmp_path: Path) -> None:
    checkpoints.save(tmp_path / checkpoints.FOLDER, small(1_000))
    (tmp_path / "episodes.csv").write_text("frames\n1\n")
    stale = checkpoints.set_aside(tmp_path)
    assert stale == tmp_path / checkpoints.STALE
    assert checkpoints.latest(tmp_path / checkpoints.FOLDER) is None  # none to resume from
    assert checkpoints.latest(stale) is not None  # nor lost
    assert (stale / "episodes.csv").read_text() == "frames\n1\n"
    assert checkpoints.set_aside(tmp_path) is None  # nothing new to set aside
    assert checkpoints.latest(stale) is not None  # the set aside stays


def test_resuming_a_finished_run_returns_it_untouched(tmp_path: Path) -> None:
    from rl_trainer.running.run import run_one
    from rl_trainer.running.settings import run_dir_for

    args = TrainArgs(frames=256, n_envs=2, out=tmp_path, progress=False, plot=False)
    first = run_one(args, 0, None)
    episodes = (first.run_dir / "episodes.csv").read_text()
    assert not (first.run_dir / checkpoints.FOLDER).exists()  # finished: none kept
    again = run_one(replace(args, resume=True, progress=True), 0, None)
    assert again.run_dir == run_dir_for(args, 0)
    assert again.summary == first.summary
    assert (first.run_dir / "episodes.csv").read_text() == episodes
    with pytest.raises(checkpoints.OtherSettings, match="frames 256, now 512"):
        run_one(replace(args, resume=True, frames=512), 0, None)  # another budget
    assert json.loads((first.run_dir / "summary.json").read_text()) == first.summary
    assert (first.run_dir / "episodes.csv").read_text() == episodes
