"""--hint-use prior and kickstart (rl_trainer.algos.hint_use) over toy envs whose observations
already carry a hint, and the evaluation at matched frames (rl_trainer.algos.evaluation)."""

from __future__ import annotations

import doctest
import functools
import math
from typing import Any, Literal

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3 import A2C, PPO
from stable_baselines3.common.policies import MultiInputActorCriticPolicy
from stable_baselines3.common.torch_layers import CombinedExtractor
from stable_baselines3.common.vec_env import DummyVecEnv

import rl_trainer.algos.hint_use
from rl_trainer.algos.evaluation import WithheldHints, greedy_success
from rl_trainer.algos.hint_use import (
    KickstartSchedule,
    check_hint_use,
    hint_onehot,
    kickstart_class,
    kickstart_pass,
    prior_policy_class,
    withheld,
)
from rl_trainer.domains.base import OneHotHints

K = 5
pytestmark = pytest.mark.usefixtures("one_torch_thread")


class HintedToy(gym.Env[Any, Any]):
    """Ten-step episodes over a random vector; the observation shows ``hint`` (one-hot) when
    ``hinted``, and action ``legal`` masks the last action out."""

    def __init__(self, hint: int | None = 2, *, masked: bool = False) -> None:
        self.hint = hint
        self.masked = masked
        self.observation_space: spaces.Dict = spaces.Dict(
            {
                "x": spaces.Box(0.0, 1.0, (3,), dtype=np.float32),
                "hint": spaces.Box(0.0, 1.0, (K,), dtype=np.float32),
                "hint_available": spaces.Box(0.0, 1.0, (1,), dtype=np.float32),
            }
        )
        self.action_space: spaces.Discrete = spaces.Discrete(K)
        self._t = 0

    def _obs(self) -> dict[str, np.ndarray]:
        onehot = np.zeros(K, dtype=np.float32)
        if self.hint is not None:
            onehot[self.hint] = 1.0
        available = np.array([float(self.hint is not None)], dtype=np.float32)
        x = self.np_random.random(3).astype(np.float32)
        return {"x": x, "hint": onehot, "hint_available": available}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        self._t = 0
        return self._obs(), {}

    def step(self, action: int) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        self._t += 1
        done = self._t >= 10
        # the hint wrapper's per-step record (rl_trainer.core.wrappers), which the prior's
        # head start counts
        info = {"is_success": action == 0, "hint": {"available": self.hint is not None}}
        return self._obs(), float(action == 0), done, False, info

    def action_masks(self) -> np.ndarray:
        mask = np.ones(K, dtype=bool)
        if self.masked:
            mask[K - 1] = False
        return mask


def batch(hint: int | None, n: int = 16) -> dict[str, torch.Tensor]:
    onehot = torch.zeros((n, K))
    if hint is not None:
        onehot[:, hint] = 1.0
    available = torch.full((n, 1), float(hint is not None))
    return {"x": torch.rand((n, 3)), "hint": onehot, "hint_available": available}


def prior_ppo(follow: float = 0.5, env: gym.Env[Any, Any] | None = None, **kw: Any) -> Any:
    venv = DummyVecEnv([lambda: env or HintedToy()])
    policy_kwargs = {"features_extractor_class": CombinedExtractor, "n_actions": K}
    policy_kwargs |= {"follow": follow, **kw}
    policy = prior_policy_class(MultiInputActorCriticPolicy)
    return PPO(policy, venv, n_steps=32, batch_size=32, policy_kwargs=policy_kwargs, seed=0)


def probs(model: Any, obs: dict[str, torch.Tensor], **kw: Any) -> torch.Tensor:
    with torch.no_grad():
        p: torch.Tensor = model.policy.get_distribution(obs, **kw).distribution.probs
    return p


def test_docstring_examples() -> None:
    assert doctest.testmod(rl_trainer.algos.hint_use).failed == 0


@pytest.mark.parametrize("follow", [0.3, 0.5, 0.8])
def test_prior_follows_an_available_hint_with_the_initialised_probability(follow: float) -> None:
    model = prior_ppo(follow)
    p = probs(model, batch(hint=2))
    assert p[:, 2].mean().item() == pytest.approx(follow, abs=0.02)
    # the other actions share the rest about evenly: the prior adds to the hint alone
    others = p[:, [0, 1, 3, 4]]
    assert others.mean().item() == pytest.approx((1 - follow) / (K - 1), abs=0.02)


def test_prior_leaves_the_policy_unchanged_where_no_hint_is_available() -> None:
    model = prior_ppo()
    obs = batch(hint=None)
    before = probs(model, obs)
    with torch.no_grad():
        model.policy.action_net.w.fill_(3.0)  # a much larger trust
    assert torch.equal(probs(model, obs), before)
    assert probs(model, batch(hint=1))[:, 1].mean() > 0.99  # where there is a hint, it acts


def test_prior_trust_is_learnt_and_can_fall_below_its_start() -> None:
    """A hint that leads nowhere (the toy's reward is for action 0, the hint says 2): PPO
    lowers the trust, since it is a parameter like any other (and moves fast)."""
    model = prior_ppo()
    trust0 = model.policy.hint_trust(batch(hint=2)).mean().item()
    model.learn(1_024)
    assert model.policy.hint_trust(batch(hint=2)).mean().item() < trust0


@pytest.mark.parametrize(
    ("unit", "hint", "expected"),
    [
        ("hinted", 2, [1.0, 0.5, 0.0, 0.0]),
        ("hinted", None, [1.0] * 4),  # no hint shown: the hinted steps' clock stands still
        ("frames", 2, [1.0, 0.5, 0.0, 0.0]),
        ("frames", None, [1.0, 0.5, 0.0, 0.0]),  # frames go by, hints or not
    ],
)
def test_the_head_start_falls_with_its_unit_and_leaves_the_earned_trust(
    unit: Literal["frames", "hinted"], hint: int | None, expected: list[float]
) -> None:
    """--prior-decay: the head start g0 falls over frames, or over hinted steps only, set
    at each rollout's start; the learnt part speed·w is untouched."""
    from rl_trainer.algos.callbacks import PriorHeadStart

    model = prior_ppo(env=HintedToy(hint=hint))
    head = model.policy.action_net
    assert head.head_start.item() == 1.0
    seen: list[float] = []

    class Record(PriorHeadStart):
        def _on_rollout_start(self) -> None:
            super()._on_rollout_start()
            seen.append(head.head_start.item())

    model.learn(128, callback=Record(over=64, unit=unit))  # rollouts at 0, 32, 64, 96 frames
    assert seen == pytest.approx(expected)
    assert head.hinted_steps.item() == (128 if hint is not None else 0)
    if hint is not None:
        trust = model.policy.hint_trust(batch(hint=2)).mean().item()
        assert trust == pytest.approx(head.speed * head.w.item())


def test_a_floor_keeps_the_trust_from_going_below_it() -> None:
    """--prior-floor 0: a source learnt to be useless is ignored, not followed against."""
    model = prior_ppo(floor=0.0)
    obs = batch(hint=2)
    with torch.no_grad():
        model.policy.action_net.w.fill_(-1.0)  # a trust of log 4 - 50 without the floor
    assert torch.all(model.policy.hint_trust(obs) == 0.0)
    unfloored = prior_ppo()
    with torch.no_grad():
        unfloored.policy.action_net.w.fill_(-1.0)
    assert torch.all(unfloored.policy.hint_trust(obs) < -40)
    with torch.no_grad():
        model.policy.action_net.w.fill_(0.0)  # above the floor it changes nothing
    assert model.policy.hint_trust(obs).mean().item() == pytest.approx(math.log(K - 1))


def test_at_the_floor_the_trust_may_rise_again_but_not_fall_further() -> None:
    """A clamp would leave the trust no gradient at the floor: it would never move again."""
    model = prior_ppo(floor=0.0)
    w = model.policy.action_net.w
    with torch.no_grad():
        w.fill_(-1.0)  # at the floor
    (-model.policy.hint_trust(batch(hint=2)).sum()).backward()  # a loss that wants it up
    assert w.grad is not None
    assert w.grad.item() < 0  # gradient descent raises it
    w.grad = None
    model.policy.hint_trust(batch(hint=2)).sum().backward()  # one that wants it down
    assert w.grad is not None
    assert w.grad.item() == 0.0


def test_a_state_gate_moves_the_trust_about_as_fast_as_the_scalar() -> None:
    """Adam moves each weight about a learning rate a step: the gate's many weights must
    not move the trust width times as far as the scalar's one."""

    def step_of(gate: str) -> float:
        model = prior_ppo(gate=gate)
        obs = batch(hint=2)
        params = [p for n, p in model.policy.named_parameters() if "action_net" in n]
        before: float = model.policy.hint_trust(obs).mean().item()
        optimizer = torch.optim.Adam(params, lr=1e-3)
        (-model.policy.hint_trust(obs).mean()).backward()
        optimizer.step()
        after: float = model.policy.hint_trust(obs).mean().item()
        return after - before

    scalar, state = step_of("scalar"), step_of("state")
    assert scalar > 0
    assert state < 3 * scalar


def test_a_prior_model_saves_and_loads_its_head_start(tmp_path: Any) -> None:
    model = prior_ppo()
    with torch.no_grad():
        model.policy.action_net.head_start.fill_(0.25)
        model.policy.action_net.hinted_steps.fill_(1234)
    model.save(tmp_path / "model.zip")
    loaded = PPO.load(tmp_path / "model.zip")
    head: Any = loaded.policy.action_net
    assert head.head_start.item() == 0.25
    assert head.hinted_steps.item() == 1234  # a resumed run goes on from it
    obs = batch(hint=2)
    assert torch.allclose(probs(loaded, obs), probs(model, obs))


def test_state_gate_starts_at_the_scalar_trust() -> None:
    model = prior_ppo(gate="state")
    assert model.policy.action_net.gate is not None
    assert probs(model, batch(hint=2))[:, 2].mean().item() == pytest.approx(0.5, abs=0.02)


def test_prior_respects_action_masks() -> None:
    from sb3_contrib import MaskablePPO
    from sb3_contrib.common.maskable.policies import MaskableMultiInputActorCriticPolicy

    venv = DummyVecEnv([lambda: HintedToy(hint=K - 1, masked=True)])
    policy = prior_policy_class(MaskableMultiInputActorCriticPolicy)
    policy_kwargs = {"features_extractor_class": CombinedExtractor, "n_actions": K}
    model = MaskablePPO(policy, venv, n_steps=32, batch_size=32, policy_kwargs=policy_kwargs)
    masks = np.ones((16, K), dtype=bool)
    masks[:, K - 1] = False
    p = probs(model, batch(hint=K - 1), action_masks=masks)
    assert torch.all(p[:, K - 1] == 0)  # the hinted action is illegal: never taken
    assert torch.allclose(p.sum(dim=1), torch.ones(16))
    model.learn(64)  # rollouts and updates run with the masks


def test_kickstart_weight_follows_its_schedule() -> None:
    schedule = KickstartSchedule(weight=4.0, decay=2.0)  # half-way down at the end
    algo = kickstart_class(PPO)
    model = algo(
        "MultiInputPolicy",
        DummyVecEnv([HintedToy]),
        n_steps=32,
        batch_size=32,
        kickstart=schedule,
        n_hint_actions=K,
        seed=0,
    )
    assert model.kickstart_weight == 4.0
    model.learn(128)  # updates at 32, 64, 96 and 128 frames
    assert model.kickstart_weight == pytest.approx(schedule.at(1.0)) == pytest.approx(2.0)
    assert KickstartSchedule(weight=3.0, decay=0.0).at(0.0) == 0.0


def rollout(model: Any) -> None:
    """Fills the model's rollout buffer (what ``learn`` does before ``train``)."""
    _, callback = model._setup_learn(model.n_steps, None)
    model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_steps)


def test_kickstart_moves_the_policy_to_the_hint_and_only_on_hinted_steps() -> None:
    for hint, moves in ((3, True), (None, False)):
        venv = DummyVecEnv([functools.partial(HintedToy, hint=hint)])
        model = A2C("MultiInputPolicy", venv, n_steps=32)
        rollout(model)
        obs = batch(hint=None)  # the teacher's loss is on the state with the hint withheld
        before_p = probs(model, obs)[:, 3].mean().item()
        before = [p.detach().clone() for p in model.policy.parameters()]
        losses = [kickstart_pass(model, 1.0, K) for _ in range(20)]
        after = list(model.policy.parameters())
        if moves:
            assert probs(model, obs)[:, 3].mean().item() > before_p + 0.1
            assert losses[-1] is not None
            assert losses[0] is not None
            assert losses[-1] < losses[0]
        else:
            assert losses == [None] * 20
            assert all(torch.equal(a, b) for a, b in zip(before, after, strict=True))


def test_withheld_observations_show_the_neutral_hint_in_either_encoding() -> None:
    onehot = withheld(batch(hint=2, n=3), K)
    assert not onehot["hint"].any()
    assert not onehot["hint_available"].any()
    raw_index = {"hint": torch.tensor([[1.0], [2.0]]), "hint_available": torch.ones((2, 1))}
    assert withheld(raw_index, K)["hint"].tolist() == [[K], [K]]


def test_hint_onehot_reads_both_encodings() -> None:
    onehot = batch(hint=2, n=3)
    assert hint_onehot(onehot, K).argmax(dim=1).tolist() == [2, 2, 2]
    raw_index = {
        "hint": torch.tensor([[1.0], [float(K)]]),
        "hint_available": torch.tensor([[1.0], [0.0]]),
    }
    assert hint_onehot(raw_index, K).tolist() == [[0, 1, 0, 0, 0], [0, 0, 0, 0, 0]]


@pytest.mark.parametrize(
    ("algo", "encoding", "error"),
    [
        ("dqn", "onehot", "ppo and a2c"),
        ("reinforce", "onehot", "ppo and a2c"),
        ("ppo", "structured", "onehot or index"),
    ],
)
def test_modes_refuse_what_cannot_take_them(algo: str, encoding: str, error: str) -> None:
    with pytest.raises(ValueError, match=error):
        check_hint_use("prior", algo, encoding, "oracle")
    check_hint_use("observation", algo, encoding, "oracle")  # today's method takes any
    check_hint_use("prior", algo, encoding, "none")  # a baseline has no hint to use


class Fixed:
    """A policy that always plays ``action``."""

    def __init__(self, action: int) -> None:
        self.action = action
        self.seen: list[dict[str, np.ndarray]] = []

    def predict(self, obs: dict[str, np.ndarray], **_: Any) -> tuple[np.ndarray, None]:
        self.seen.append(obs)
        return np.full(len(obs["x"]), self.action), None


@pytest.mark.parametrize(("action", "expected"), [(0, 1.0), (1, 0.0)])
def test_withheld_eval_plays_the_episodes_with_the_neutral_hint(
    action: int, expected: float
) -> None:
    venv = WithheldHints(DummyVecEnv([HintedToy] * 3), OneHotHints(["a"] * K))
    policy = Fixed(action)
    assert greedy_success(policy, venv, episodes=10, masked=False) == expected
    assert policy.seen
    assert all(not obs["hint"].any() for obs in policy.seen)
    assert all(not obs["hint_available"].any() for obs in policy.seen)
    # 10 episodes over 3 envs: 3, 3 and 4 of 10 steps each (the longest env's share)
    assert len(policy.seen) == 40


@pytest.mark.slow
@pytest.mark.parametrize(
    ("env", "hint_use"),
    [
        ("BabyAI-GoToObj-v0", "prior"),
        ("BabyAI-GoToObj-v0", "kickstart"),
        ("BabyAI-GoToObj-v0", "prior+kickstart"),
        ("tictactoe_v3", "prior"),  # MaskablePPO
        ("tictactoe_v3", "kickstart"),
    ],
)
def test_a_run_records_its_mode_and_its_success_with_the_hints_withheld(
    tmp_path: Any, env: str, hint_use: str
) -> None:
    from rl_trainer.running.run import run_one
    from rl_trainer.train import TrainArgs

    args = TrainArgs(
        env=env,
        hints="oracle",
        hint_use=hint_use,  # type: ignore[arg-type]
        frames=512,
        n_envs=2,
        ppo_steps=128,
        eval_every=256,
        eval_episodes=4,
        out=tmp_path,
        progress=False,
        plot=False,
        torch_threads=1,
    )
    summary = run_one(args, 0, None).summary
    assert summary["hint_use"] == hint_use
    # The prior's default keeps its head start: no decay in the label.
    assert summary["method"] == f"oracle f=1 {hint_use}"
    evaluation = summary["evaluation"]
    assert evaluation["frames"] == [256, 512]
    for view in ("withheld", "hinted"):  # the oracle is cheap: shown as well as withheld
        assert evaluation[view]["greedy"][0] is None  # greedy at the last point only
        assert 0.0 <= evaluation[view]["greedy"][-1] <= 1.0
        assert 0.0 <= evaluation[view]["sampling"][-1] <= 1.0
    assert evaluation["withheld"]["sampling"][0] is not None
    assert evaluation["hinted"]["sampling"][0] is None  # shown at every second point
    assert ("hint_prior" in summary) == hint_use.startswith("prior")
    # the run's settings travel in its summary (results/ keeps summaries and episodes only)
    assert summary["config"]["hint_use"] == hint_use
    assert summary["config"]["env"] == env


def test_a_run_lets_the_head_start_fall_with_prior_decay(tmp_path: Any) -> None:
    from rl_trainer.running.run import run_one
    from rl_trainer.train import TrainArgs

    def head_start(decay: float) -> float:
        args = TrainArgs(
            hints="oracle",
            hint_use="prior",
            prior_decay=decay,
            frames=512,
            n_envs=2,
            ppo_steps=128,  # rollouts start at 0 and 256 frames
            eval_episodes=0,
            out=tmp_path / str(decay),
            progress=False,
            plot=False,
            torch_threads=1,
        )
        summary = run_one(args, 0, None).summary
        # runs with another decay do not share a folder
        assert summary["method"] == "oracle f=1 prior" + (f" d={decay:g}" if decay else "")
        return float(summary["hint_prior"]["head_start"])

    # the oracle is shown at every step: 256 hinted steps at the second rollout's start
    assert head_start(0.5) == 0.0
    assert head_start(1.0) == 0.5
    assert head_start(0.0) == 1.0  # no decay: the head start stays


@pytest.mark.slow
def test_a_baseline_gets_the_same_evaluation_without_hints(tmp_path: Any) -> None:
    """The figure a hinted agent's withheld success compares with: a greedy policy can loop
    where the sampled one escapes, so the baseline's training success is not it."""
    from rl_trainer.running.run import run_one
    from rl_trainer.train import TrainArgs

    args = TrainArgs(
        frames=256, n_envs=2, eval_episodes=4, out=tmp_path, progress=False, plot=False
    )
    summary = run_one(args, 0, None).summary
    assert "hint_use" not in summary
    evaluation = summary["evaluation"]
    assert evaluation["episodes"] == 4
    assert evaluation["frames"][-1] == 256
    assert "hinted" not in evaluation  # nothing to show


def test_the_results_page_reads_a_runs_noise_from_its_settings_not_its_label() -> None:
    from pathlib import Path

    from rl_trainer.reporting.report import Group
    from rl_trainer.reporting.results_page import noise_of

    def group(method: str, **config: Any) -> Group:
        summary = {"method": method, "config": config} if config else {"method": method}
        return Group("BabyAI-GoToObj-v0", "ppo", method, (Path("seed0"),), (summary,))

    settings = {"hint_every": 1, "hint_use": "observation"}
    assert noise_of(group("my label", hints="noisy", noise=0.75, **settings)) == 0.75
    assert noise_of(group("my oracle", hints="oracle", noise=0.2, **settings)) == 0.0
    prior = {**settings, "hint_use": "prior"}  # another method: not the robustness sweep's
    assert noise_of(group("noisy q=0.5 prior", hints="noisy", noise=0.5, **prior)) is None
    assert noise_of(group("noisy q=0.5")) == 0.5  # a run that predates its settings


class IndexHintedToy(HintedToy):
    """The same toy with the hint as an index (``K`` meaning none), a Discrete space."""

    def __init__(self, hint: int | None = 2) -> None:
        super().__init__(hint)
        spaces_ = dict(self.observation_space.spaces)
        spaces_["hint"] = spaces.Discrete(K + 1)
        self.observation_space = spaces.Dict(spaces_)

    def _obs(self) -> dict[str, np.ndarray]:
        obs = super()._obs()
        obs["hint"] = np.array(K if self.hint is None else self.hint, dtype=np.int64)
        return obs


def test_prior_reads_an_index_hint_in_rollouts_and_updates() -> None:
    model = prior_ppo(env=IndexHintedToy())
    index = {"x": torch.rand((4, 3)), "hint": torch.full((4,), 2.0)}
    index["hint_available"] = torch.ones((4, 1))
    assert probs(model, index)[:, 2].mean().item() == pytest.approx(0.5, abs=0.02)
    model.learn(64)  # the buffer's (B, 1) index, one-hot by SB3 into (B, 1, K+1)
    index["hint"] = torch.full((4,), float(K))
    index["hint_available"] = torch.zeros((4, 1))
    assert probs(model, index).max().item() < 0.5  # no hint: no prior


def test_the_teachers_loss_leaves_the_priors_trust_alone() -> None:
    """With the hint withheld the trust's gradient is 0, and Adam must not step it along
    its momentum either."""
    algo = kickstart_class(PPO)
    policy = prior_policy_class(MultiInputActorCriticPolicy)
    policy_kwargs = {"features_extractor_class": CombinedExtractor, "n_actions": K}
    model = algo(
        policy,
        DummyVecEnv([HintedToy]),
        n_steps=32,
        batch_size=32,
        policy_kwargs=policy_kwargs,
        kickstart=KickstartSchedule(weight=1.0, decay=0.0),  # no pass inside learn()
        n_hint_actions=K,
        seed=0,
    )
    model.learn(64)  # PPO moves w and fills Adam's moments
    w = model.policy.action_net.w.item()
    rollout(model)
    assert kickstart_pass(model, 1.0, K) is not None
    assert model.policy.action_net.w.item() == w


def test_kickstart_skips_hints_that_are_illegal_where_they_are_shown() -> None:
    from sb3_contrib import MaskablePPO

    venv = DummyVecEnv([lambda: HintedToy(hint=K - 1, masked=True)])
    model = kickstart_class(MaskablePPO)("MultiInputPolicy", venv, n_steps=32, n_hint_actions=K)
    rollout(model)
    assert kickstart_pass(model, 1.0, K) is None  # every hint was the masked action


def test_a_kickstarted_model_saves_and_loads(tmp_path: Any) -> None:
    algo = kickstart_class(PPO)
    model = algo(
        "MultiInputPolicy",
        DummyVecEnv([HintedToy]),
        n_steps=32,
        batch_size=32,
        kickstart=KickstartSchedule(weight=3.0, decay=0.7),
        n_hint_actions=K,
    )
    model.save(tmp_path / "model.zip")
    loaded = algo.load(tmp_path / "model.zip")
    assert loaded.kickstart == KickstartSchedule(weight=3.0, decay=0.7)
    assert loaded.n_hint_actions == K


@pytest.mark.parametrize(
    ("settings", "error"),
    [
        ({"follow": 1.0}, "prior-follow"),
        ({"follow": 0.0}, "prior-follow"),
        ({"kickstart_weight": -1.0}, "at least 0"),
        ({"kickstart_decay": -0.1}, "at least 0"),
        ({"prior_decay": -0.5}, "at least 0"),
    ],
)
def test_bad_mode_settings_are_refused_before_a_run_starts(
    settings: dict[str, float], error: str
) -> None:
    with pytest.raises(ValueError, match=error):
        check_hint_use("prior+kickstart", "ppo", "onehot", "oracle", **settings)
