"""The policy evaluated at matched frames: what the agent learnt of the task itself.

A hinted run's training success says how well the agent does with its teacher beside it; an
agent that only copies the hint scores as well as the hint. At each evaluation point the
current policy plays ``episodes`` episodes on held-out levels:

- **withheld**: the neutral hint at every step (``hint_available = 0``), **sampling** its
  actions as in training (the headline) and greedily (a second figure: a deterministic
  Minigrid policy loops where the sampled one escapes, so greedy alone under-reads a policy
  that learnt the task);
- **hinted**: with the run's hints shown, where the source is cheap (oracle, noisy, random),
  on the same levels, at every second point and the last.

The levels are the same for every run and every point: episode ``k`` of an evaluation is
reset with seed ``EVAL_SEED_BASE + k`` on a vector of ``EVAL_ENVS`` envs of its own, whatever
the run's seed or ``--n-envs``, and training never resets with a seed that high. The
policy's sampling draws from a torch RNG forked for the evaluation and seeded alike, so that
an evaluation neither changes training's random stream nor differs between two runs by luck.

A baseline is evaluated the same way (its observations carry no hint at all), so that every
run, the baseline included, has one curve at the same frames.

>>> eval_seeds(5, n_envs=2)
[[1000000000, 1000000002, 1000000004], [1000000001, 1000000003]]
>>> default_every(100_000), default_every(12_000)
(10000, 10000)
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Mapping
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

from rl_trainer.core.wrappers import hinted_space, with_neutral_hints
from rl_trainer.domains.base import HintEncoder, is_success

EVAL_SEED_BASE = 1_000_000_000
"""Evaluation episode ``k`` is reset with this seed plus ``k``; a training run's envs are
seeded from its (small) seed upwards, so the two sets are disjoint for any seed below it."""
EVAL_ENVS = 8
"""Envs per evaluation vector, the same for every run, so that the levels are too."""
EVAL_TORCH_SEED = 12_345
"""The torch seed of an evaluation's sampling (in a forked RNG: training's is untouched)."""
POINTS = 10
"""Evaluation points in a run by default (``--eval-every`` unset), at most: fewer for a run
under ``POINTS × MIN_EVERY`` frames."""
MIN_EVERY = 10_000
"""The fewest frames between two default points: a point (32 episodes, a view or two) costs
about as much wall time as 1,000-1,400 frames of training, so closer points would cost a
short run more than the 15% the default promises (a 12,000-frame oracle run took twice its
training's time at ten points)."""
THRESHOLDS = (0.25, 0.5, 0.75, 0.9)

View = Literal["withheld", "hinted"]
Mode = Literal["sampling", "greedy"]


def default_every(frames: int) -> int:
    """Frames between two evaluation points when ``--eval-every`` is unset: a tenth of the
    run, and at least ``MIN_EVERY`` (a run shorter than that is measured at its end only)."""
    return max(frames // POINTS, MIN_EVERY)


def eval_seeds(episodes: int, n_envs: int = EVAL_ENVS) -> list[list[int]]:
    """The seeds each env of an evaluation resets with, in order: episode ``k`` is env
    ``k mod n_envs``'s, with seed ``EVAL_SEED_BASE + k``."""
    return [
        [EVAL_SEED_BASE + k for k in range(i, episodes, n_envs)]
        for i in range(min(n_envs, episodes))
    ]


class SeededResets(gym.Wrapper[Any, Any, Any, Any]):
    """Resets its env with the next of ``seeds`` each time (then on from the last + the
    vector's width, for the extra episodes an env plays while the others finish theirs)."""

    def __init__(self, env: gym.Env[Any, Any], seeds: list[int], stride: int) -> None:
        super().__init__(env)
        self._seeds = self._sequence(seeds, stride)

    @staticmethod
    def _sequence(seeds: list[int], stride: int) -> Iterator[int]:
        yield from seeds
        last = seeds[-1]
        while True:
            last += stride
            yield last

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        return self.env.reset(seed=next(self._seeds), options=options)


def seeded_factories(
    make_env: Callable[[], gym.Env[Any, Any]], episodes: int
) -> list[Callable[[], gym.Env[Any, Any]]]:
    """One factory per evaluation env, each resetting with its share of the seeds."""
    seeds = eval_seeds(episodes)
    stride = len(seeds)
    return [
        (lambda s=s: SeededResets(make_env(), s, stride))  # type: ignore[misc]
        for s in seeds
    ]


class WithheldHints(VecEnvWrapper):
    """Adds the neutral ``hint`` and ``hint_available = 0`` to every observation, so that a
    hinted policy can play without a hint source."""

    def __init__(self, venv: VecEnv, encoder: HintEncoder) -> None:
        inner = venv.observation_space
        assert isinstance(inner, spaces.Dict)
        super().__init__(venv, observation_space=hinted_space(inner, encoder))
        self.encoder = encoder

    def _neutral(self, obs: VecEnvObs) -> dict[str, np.ndarray]:
        assert isinstance(obs, dict)
        return with_neutral_hints(obs, self.encoder, self.num_envs)

    def reset(self) -> VecEnvObs:
        return self._neutral(self.venv.reset())

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        return self._neutral(obs), rewards, dones, infos


def play(
    model: Any, venv: VecEnv, episodes: int, *, deterministic: bool, masked: bool
) -> tuple[float, float]:
    """``model`` plays ``episodes`` episodes on ``venv``: the share won and the mean return.
    Each env plays its share of the episodes (SB3's ``evaluate_policy`` split, which does
    not favour short episodes); an env's extra episodes are not counted."""
    n = venv.num_envs
    targets = np.array([(episodes + n - 1 - i) // n for i in range(n)])
    counts = np.zeros(n, dtype=np.int64)
    returns = np.zeros(n)
    wins, total = 0, 0.0
    obs = venv.reset()
    while (counts < targets).any():
        if masked:
            masks = np.stack(venv.env_method("action_masks"))
            actions, _ = model.predict(obs, deterministic=deterministic, action_masks=masks)
        else:
            actions, _ = model.predict(obs, deterministic=deterministic)
        obs, rewards, dones, infos = venv.step(actions)
        returns += rewards
        for i in np.flatnonzero(dones):
            if counts[i] < targets[i]:
                counts[i] += 1
                wins += is_success(infos[i])
                total += float(returns[i])
            returns[i] = 0.0
    played = int(targets.sum())
    return wins / played, total / played


def greedy_success(model: Any, venv: VecEnv, episodes: int, *, masked: bool) -> float:
    """The share of ``episodes`` that ``model``'s greedy policy wins on ``venv``."""
    return play(model, venv, episodes, deterministic=True, masked=masked)[0]


def _curves(saved: Mapping[str, Mapping[str, list[float]]]) -> dict[str, dict[str, list[float]]]:
    return {
        view: {mode: [float(x) for x in xs] for mode, xs in d.items()} for view, d in saved.items()
    }


def _rounded(values: list[float | None]) -> list[float | None]:
    return [None if v is None else round(v, 4) for v in values]


def frames_to(
    frames: list[int], success: list[float], threshold: float
) -> tuple[float | None, bool]:
    """The frames at which the curve first reaches ``threshold``, interpolated linearly
    between the two evaluation points around it; and whether the first point already had
    (then the figure is only a bound, and None is returned for it).

    >>> frames_to([100, 200, 300], [0.1, 0.3, 0.7], 0.5)
    (250.0, False)
    >>> frames_to([100, 200], [0.6, 0.9], 0.5)
    (None, True)
    >>> frames_to([100, 200], [0.1, 0.2], 0.5)
    (None, False)
    """
    for i, value in enumerate(success):
        if value >= threshold:
            if i == 0:
                return None, True
            f0, f1, s0 = frames[i - 1], frames[i], success[i - 1]
            return round(f0 + (f1 - f0) * (threshold - s0) / (value - s0), 1), False
    return None, False


Greedy = Literal["final", "every", "never"]
"""When the greedy figure is taken: at the last point only (the default: a looping greedy
policy plays every episode to its step limit, the costliest evaluation), at every point, or
never."""


class PolicyEvaluation(BaseCallback):
    """Every ``every`` frames (at the first rollout boundary after, so that the policy just
    updated is the one measured) and at the end of training, the policy on the held-out
    levels in each of ``views`` (withheld, and hinted where given), sampling and, as
    ``greedy`` says, greedily; into TensorBoard (``eval/<view>_<mode>``) and ``summary()``.
    A greedy figure not taken at a point is None there."""

    def __init__(
        self,
        views: Mapping[View, Callable[[], VecEnv]],
        every: int,
        episodes: int,
        *,
        masked: bool = False,
        greedy: Greedy = "final",
    ) -> None:
        super().__init__()
        if every <= 0 or episodes <= 0:
            raise ValueError(f"need every > 0 and episodes > 0, got {every} and {episodes}")
        self.views = dict(views)
        self.every = every
        self.episodes = episodes
        self.masked = masked
        self.greedy = greedy
        self.frames: list[int] = []
        self.success: dict[str, dict[str, list[float | None]]] = self._empty()
        self.returns: dict[str, dict[str, list[float | None]]] = self._empty()
        self.wall_s: dict[str, float] = {}
        """Seconds spent evaluating each view, for the share of the run's wall time."""
        self._next = every

    def _empty(self) -> dict[str, dict[str, list[float | None]]]:
        return {view: {"sampling": [], "greedy": []} for view in self.views}

    def _play(self, make_venv: Callable[[], VecEnv], mode: Mode) -> tuple[float, float]:
        import torch as th

        venv = make_venv()
        try:
            with th.random.fork_rng():
                th.manual_seed(EVAL_TORCH_SEED)
                return play(
                    self.model,
                    venv,
                    self.episodes,
                    deterministic=mode == "greedy",
                    masked=self.masked,
                )
        finally:
            venv.close()

    def evaluate(self, *, final: bool = False) -> None:
        self.frames.append(int(self.num_timesteps))
        greedy = self.greedy == "every" or (final and self.greedy == "final")
        # The hinted view runs the oracle at every step, the costliest part of an
        # evaluation: at every second point (and the last) it keeps the default within 15%
        # of a 100,000-frame run's wall time.
        hinted = final or len(self.frames) % 2 == 0
        for view, make_venv in self.views.items():
            started = time.perf_counter()
            for mode in ("sampling", "greedy"):
                if (mode == "greedy" and not greedy) or (view == "hinted" and not hinted):
                    self.success[view][mode].append(None)
                    self.returns[view][mode].append(None)
                    continue
                success, mean_return = self._play(make_venv, mode)
                self.success[view][mode].append(success)
                self.returns[view][mode].append(mean_return)
                self.logger.record(f"eval/{view}_{mode}", success)
            self.wall_s[view] = self.wall_s.get(view, 0.0) + time.perf_counter() - started

    def _on_rollout_start(self) -> None:
        if self.num_timesteps >= self._next:
            while self._next <= self.num_timesteps:
                self._next += self.every
            self.evaluate()

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        if self.frames and self.frames[-1] == self.num_timesteps:
            # The last rollout's boundary was a point: measured again as the final one.
            self.frames.pop()
            for view in self.views:
                for curves in (self.success[view], self.returns[view]):
                    for values in curves.values():
                        values.pop()
        self.evaluate(final=True)

    def state_dict(self) -> dict[str, Any]:
        """The curves so far and the next evaluation's frames, for a checkpoint."""
        return {
            "frames": list(self.frames),
            "success": self.success,
            "returns": self.returns,
            "wall_s": self.wall_s,
            "next": self._next,
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.frames = [int(f) for f in state["frames"]]
        self.success = {
            v: {m: list(xs) for m, xs in d.items()} for v, d in state["success"].items()
        }
        self.returns = {
            v: {m: list(xs) for m, xs in d.items()} for v, d in state["returns"].items()
        }
        self.wall_s = {view: float(s) for view, s in state["wall_s"].items()}
        self._next = int(state["next"])

    def summary(self) -> dict[str, Any]:
        """summary.json's ``evaluation``: the frames, then per view and mode the success
        (and mean return) at each, and frames to 25/50/75/90% of the sampling curve."""
        out: dict[str, Any] = {
            "episodes": self.episodes,
            "seeds": f"{EVAL_SEED_BASE} + episode",
            "frames": self.frames,
            "wall_s": {view: round(s, 2) for view, s in self.wall_s.items()},
        }
        for view in self.views:
            out[view] = {mode: _rounded(xs) for mode, xs in self.success[view].items()}
            out[view]["return"] = {mode: _rounded(xs) for mode, xs in self.returns[view].items()}
            reached: dict[str, float | None] = {}
            before_first: list[str] = []
            points = [
                (f, x) for f, x in zip(self.frames, self.success[view]["sampling"], strict=True)
            ]
            taken = [(f, x) for f, x in points if x is not None]
            for threshold in THRESHOLDS:
                key = f"{round(threshold * 100)}"
                value, bound = frames_to([f for f, _ in taken], [x for _, x in taken], threshold)
                reached[key] = value
                if bound:
                    before_first.append(key)
            out[view]["frames_to"] = reached
            # Reached at the first point: the frames to it are at most that point's, not a
            # figure to compare.
            out[view]["reached_by_first_point"] = before_first
        return out
