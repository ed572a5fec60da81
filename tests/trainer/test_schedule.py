"""Hint schedules: the cadences, progress, uncertainty and the hint probability."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from hintrl_schemas import Hint
from hintrl_schemas.domains.minigrid import ACTIONS
from rl_trainer.core.hint_sources import HintQuery
from rl_trainer.core.schedule import HintSchedule, ScheduleConfig, sb3_policy_entropy
from rl_trainer.core.wrappers import HintObservation
from tests.trainer.toy_env import ToyGrid

FORWARD = ACTIONS.index("forward")


class Recorder:
    needs_oracle = False

    def __init__(self) -> None:
        self.calls: list[list[int]] = []

    def hints(self, queries: Sequence[HintQuery]) -> list[Hint]:
        self.calls.append([q.env_index for q in queries])
        return [Hint(action=0, action_name="left", available=True, source="oracle")] * len(queries)


def schedule(**config: object) -> HintSchedule:
    return HintSchedule(ScheduleConfig(**config), n_actions=len(ACTIONS))  # type: ignore[arg-type]


def uneven_venv() -> DummyVecEnv:
    """Two envs whose episodes last 3 and 5 steps: per-episode cadences fall out of step."""
    return DummyVecEnv([lambda: ToyGrid(3), lambda: ToyGrid(5)])


def run(venv: HintObservation, steps: int) -> list[np.ndarray]:
    """Each step's ``hint_available`` per env, from the reset on."""
    obs = venv.reset()
    assert isinstance(obs, dict)
    shown = [obs["hint_available"][:, 0].copy()]
    for _ in range(steps):
        obs, *_ = venv.step(np.full(venv.num_envs, FORWARD))
        assert isinstance(obs, dict)
        shown.append(obs["hint_available"][:, 0].copy())
    return shown


def test_the_aligned_cadence_asks_every_env_at_the_same_vector_steps() -> None:
    source = Recorder()
    venv = HintObservation(uneven_venv(), source, schedule=schedule(every=4, cadence="aligned"))
    shown = run(venv, 19)
    assert source.calls == [[0, 1]] * 5  # vector steps 0, 4, 8, 12, 16
    assert [t for t, s in enumerate(shown) if s.any()] == [0, 4, 8, 12, 16]


def test_the_episode_cadence_falls_out_of_step_and_calls_more_often() -> None:
    source = Recorder()
    venv = HintObservation(uneven_venv(), source, schedule=schedule(every=4))
    run(venv, 19)
    # Each env is due at the first step of each of its episodes (lengths 3 and 5) and at
    # its step 4: more vector steps with a call than the aligned cadence's 5.
    assert len(source.calls) > 5
    assert [0] in source.calls
    assert [1] in source.calls


def test_progress_lengthens_the_cadence_as_the_success_rate_rises() -> None:
    plan = schedule(kind="progress", every=1, every_max=9, window=4)
    assert plan.every == 1
    for success in (False, True):
        plan.episode_ended(success)
    assert plan.every == 5  # half the window succeeded: halfway from 1 to 9
    for _ in range(4):
        plan.episode_ended(True)
    assert plan.every == 9
    for _ in range(4):
        plan.episode_ended(False)
    assert plan.every == 1


def test_progress_in_the_wrapper_asks_less_once_the_episodes_succeed() -> None:
    source = Recorder()
    # ToyGrid's episodes all succeed: after the first, the cadence is every_max.
    venv = HintObservation(
        DummyVecEnv([lambda: ToyGrid(10)]),
        source,
        schedule=schedule(kind="progress", every=1, every_max=5, window=10),
    )
    shown = run(venv, 29)
    first, later = shown[:10], shown[10:]
    assert sum(s[0] for s in first) == 10  # k=1 in the first episode
    assert [t for t, s in enumerate(later) if s[0]] == [0, 5, 10, 15]  # then k=5


def test_uncertainty_asks_only_where_the_policy_is_unsure_on_the_neutral_observation() -> None:
    source = Recorder()
    plan = schedule(kind="uncertainty", threshold=0.5)
    seen: list[Mapping[str, np.ndarray]] = []

    def entropy(obs: Mapping[str, np.ndarray], masks: np.ndarray | None) -> np.ndarray:
        assert masks is None  # Minigrid has no action masks
        seen.append(obs)
        most = math.log(len(ACTIONS))
        return np.array([0.9 * most, 0.1 * most])  # env 0 unsure, env 1 sure

    venv = HintObservation(uneven_venv(), source, schedule=plan)
    venv.reset()  # before the policy exists: every due env is asked
    assert source.calls == [[0, 1]]
    plan.set_policy(entropy)
    for _ in range(6):
        venv.step(np.full(2, FORWARD))
    assert source.calls[1:] == [[0]] * 6
    assert plan.skipped["certain"] == 6
    assert all(obs["hint_available"].sum() == 0 and obs["hint"].sum() == 0 for obs in seen)
    assert plan.asked == 8


def test_an_uncertainty_budget_asks_about_that_share_of_the_most_uncertain_envs() -> None:
    # Entropies near log |A| (an early PPO policy): a fixed threshold of 0.5 would ask all.
    rng = np.random.default_rng(0)
    plan = schedule(kind="uncertainty", threshold=0.5, budget=0.25)
    values = rng.uniform(0.90, 0.99, size=(400, 8))
    step = iter(values)
    plan.set_policy(lambda _obs, _masks: next(step) * math.log(len(ACTIONS)))
    steps = np.zeros(8, dtype=np.int64)
    chosen = [plan.due(steps, dict) for _ in range(len(values))]
    asked = sum(len(c) for c in chosen)
    assert 0.22 < asked / values.size < 0.28
    assert plan.skipped["certain"] == values.size - asked
    later = [(v, c) for v, c in zip(values[100:], chosen[100:], strict=True) if c]
    # the asked envs are the unsure ones: above the running quantile, near 0.9675
    assert min(v[c].min() for v, c in later) > 0.95
    assert plan.summary()["budget"] == 0.25
    assert 0.95 < plan.summary()["threshold_at_end"] < 0.98


def test_a_budget_asks_its_share_of_envs_whose_entropies_are_equal() -> None:
    plan = schedule(kind="uncertainty", budget=0.5)
    plan.set_policy(
        lambda _obs, _masks: np.full(8, 0.7)
    )  # every env the same (a first observation)
    steps = np.zeros(8, dtype=np.int64)
    asked = sum(len(plan.due(steps, dict)) for _ in range(200))
    assert asked / (200 * 8) == pytest.approx(0.5, abs=0.05)


def test_the_budget_follows_the_entropy_as_it_falls() -> None:
    plan = schedule(kind="uncertainty", budget=0.5, budget_window=64)
    level = iter(np.repeat([0.95, 0.3], 100))  # the policy grows sure: every entropy falls
    plan.set_policy(lambda _obs, _masks: np.full(8, next(level)) + np.linspace(0, 0.01, 8))
    steps = np.zeros(8, dtype=np.int64)
    asked = [len(plan.due(steps, dict)) for _ in range(200)]
    assert sum(asked[-50:]) / (50 * 8) == pytest.approx(0.5, abs=0.1)  # still half


def test_a_hint_is_given_with_the_hint_probability() -> None:
    plan = schedule(probability=0.5)
    steps = np.zeros(8, dtype=np.int64)
    asked = sum(len(plan.due(steps, dict)) for _ in range(500))
    assert 0.45 < asked / 4000 < 0.55
    assert plan.skipped["probability"] == 4000 - asked
    never = schedule(probability=0.0)
    assert all(not never.due(steps, dict) for _ in range(50))


def test_a_skipped_hint_is_the_neutral_one() -> None:
    venv = HintObservation(uneven_venv(), Recorder(), schedule=schedule(probability=0.0))
    for available in run(venv, 5):
        assert available.sum() == 0


@pytest.mark.parametrize(
    "config",
    [
        {"every": 0},
        {"every": 5, "every_max": 2},
        {"probability": 1.5},
        {"threshold": -0.1},
        {"budget": 0.0},
        {"budget_window": 0},
    ],
)
def test_impossible_settings_are_refused(config: dict[str, float]) -> None:
    with pytest.raises(ValueError, match=r"must be|need"):
        ScheduleConfig(**config)  # type: ignore[arg-type]


def test_the_entropy_of_a_real_ppo_policy_is_one_number_per_env_within_its_bounds() -> None:
    from stable_baselines3 import PPO

    from rl_trainer.domains.minigrid import features_extractor

    venv = HintObservation(uneven_venv(), Recorder())
    model = PPO(
        "MultiInputPolicy",
        venv,
        n_steps=8,
        batch_size=16,
        policy_kwargs={"features_extractor_class": features_extractor(), "normalize_images": False},
        device="cpu",
    )
    obs = venv.reset()
    assert isinstance(obs, dict)
    entropy = sb3_policy_entropy(model)(obs, None)
    assert entropy.shape == (2,)
    assert np.all((entropy > 0) & (entropy <= math.log(len(ACTIONS)) + 1e-6))


def test_on_a_masked_domain_the_entropy_is_a_share_of_log_the_legal_actions() -> None:
    plan = HintSchedule(ScheduleConfig(kind="uncertainty", threshold=0.5), n_actions=129)
    masks = np.zeros((3, 129), dtype=bool)
    masks[0, :4] = True  # four legal actions, the policy fairly unsure among them
    masks[1, :4] = True  # the same four, the policy sure
    masks[2, 7] = True  # one legal action: nothing to judge
    plan.set_policy(lambda _obs, _masks: np.log(4) * np.array([0.9, 0.1, 0.0]))
    # Over log 129 env 0's entropy would be 0.26 of the largest, and it would be skipped.
    assert plan.due(np.zeros(3, dtype=np.int64), dict, lambda: masks) == [0]
    assert plan.skipped["certain"] == 2


def dond_venv(schedule: HintSchedule | None = None) -> HintObservation:
    from rl_trainer.domains import get_domain

    domain = get_domain("dond")
    venv = DummyVecEnv([lambda: domain.make_env("DoND-heuristic-v0", oracle=True)] * 2)
    venv.seed(0)
    return HintObservation(venv, Recorder(), domain=domain, schedule=schedule)


def test_the_wrapper_hands_the_schedule_each_env_s_legal_actions() -> None:
    seen: list[np.ndarray | None] = []

    def entropy(obs: Mapping[str, np.ndarray], masks: np.ndarray | None) -> np.ndarray:
        seen.append(masks)
        return np.ones(2)

    venv = dond_venv(HintSchedule(ScheduleConfig(kind="uncertainty"), n_actions=129))
    venv.schedule.set_policy(entropy)
    venv.reset()
    legal = np.stack(venv.env_method("action_masks"))
    assert seen[-1] is not None
    assert np.array_equal(seen[-1], legal)
    assert legal.sum(axis=1).max() < 129


def test_a_maskable_ppo_policy_s_entropy_is_over_the_legal_actions() -> None:
    import torch
    from sb3_contrib import MaskablePPO

    from rl_trainer.domains import get_domain

    venv = dond_venv()
    policy_kwargs = {"features_extractor_class": get_domain("dond").features_extractor()}
    model = MaskablePPO(
        "MultiInputPolicy",
        venv,
        n_steps=8,
        batch_size=16,
        device="cpu",
        policy_kwargs=policy_kwargs,
    )
    obs = venv.reset()
    assert isinstance(obs, dict)
    masks = np.stack(venv.env_method("action_masks"))
    entropy = sb3_policy_entropy(model)(obs, masks)
    with torch.no_grad():
        tensor, _ = model.policy.obs_to_tensor(obs)
        unmasked = model.policy.get_distribution(tensor).distribution
        assert isinstance(unmasked, torch.distributions.Categorical)
        logits = unmasked.logits
    for i in range(2):
        legal = torch.as_tensor(masks[i])
        p = torch.softmax(logits[i][legal], dim=-1)
        assert entropy[i] == pytest.approx(float(-(p * p.log()).sum()), rel=1e-4)
        assert entropy[i] <= math.log(int(legal.sum())) + 1e-6


def test_uncertainty_without_an_action_distribution_is_refused_clearly() -> None:
    from rl_trainer.algos.masked_dqn import MaskedDQN
    from rl_trainer.algos.reinforce import Reinforce
    from rl_trainer.domains import get_domain

    venv = dond_venv()
    features = get_domain("dond").features_extractor()
    for model in (
        Reinforce(venv, seed=0, features_extractor=features, masked=True),
        MaskedDQN(venv, seed=0),
    ):
        with pytest.raises(ValueError, match="--schedule uncertainty needs a policy"):
            sb3_policy_entropy(model)
