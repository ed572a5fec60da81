"""A run's parts made from its settings: its envs, its hint source, its hint schedule, the
hint wrapper and the evaluation on held-out levels."""

from __future__ import annotations

import functools
from dataclasses import replace
from typing import TYPE_CHECKING, Any

from rl_trainer.core.client import HintClient
from rl_trainer.core.hint_sources import (
    HintProvider,
    NoisyOracleHints,
    OracleHints,
    RandomHints,
    ServerHints,
)
from rl_trainer.core.schedule import (
    HintSchedule,
    ScheduleConfig,
    parse_withdraw,
    sb3_policy_entropy,
)
from rl_trainer.core.warm_up import DEFAULT_DEADLINE_MS
from rl_trainer.domains import get_domain
from rl_trainer.resolution import domain_of, resolved
from rl_trainer.running.settings import CHEAP_SOURCES, ServerURLs, prompt_options
from rl_trainer.train import TrainArgs

if TYPE_CHECKING:
    from rl_trainer.algos.evaluation import PolicyEvaluation
    from rl_trainer.core.state_sample import StateSample
    from rl_trainer.core.wrappers import HintObservation


def _make_env(
    domain: str, env_id: str | None, oracle: bool, options: Any, oracle_sample: float = 1.0
) -> Any:
    # By name, so that a SubprocVecEnv's worker imports the domain instead of unpickling it.
    return get_domain(domain).make_env(
        env_id, oracle=oracle, options=options, oracle_sample=oracle_sample
    )


def make_vec_env(args: TrainArgs, seed: int, *, oracle: bool, oracle_sample: float = 1.0) -> Any:
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    args = resolved(args)
    domain = domain_of(args)
    options = domain.options_from(args)
    factory = functools.partial(_make_env, domain.name, args.env, oracle, options, oracle_sample)
    vec_cls = SubprocVecEnv if args.vec == "subproc" else DummyVecEnv
    venv = vec_cls([factory] * args.n_envs)
    venv.seed(seed)
    return venv


def state_sample(args: TrainArgs, venv: Any, seed: int) -> StateSample | None:
    """``venv`` keeping a sample of ``--save-states`` visited states (None without one)."""
    if args.save_states <= 0:
        return None
    from rl_trainer.core.saved_states import StateReservoirs
    from rl_trainer.core.state_sample import StateSample

    args = resolved(args)
    return StateSample(
        venv,
        StateReservoirs(args.save_states, args.frames, seed),
        domain=domain_of(args),
        env_id=str(args.env),
        seed=seed,
        history=args.history,
        options=prompt_options(args),
    )


def provider_for(args: TrainArgs, seed: int, server_url: ServerURLs) -> HintProvider | None:
    if args.hints == "none":
        return None
    actions = domain_of(args).actions
    if args.hints == "oracle":
        return OracleHints(actions)
    if args.hints == "noisy":
        return NoisyOracleHints(actions, args.noise, seed)
    if args.hints == "random":
        return RandomHints(actions, seed)
    assert server_url is not None
    deadline_ms = args.deadline_ms or DEFAULT_DEADLINE_MS
    client = HintClient(
        server_url,
        timeout_s=deadline_ms / 1000 + 0.5,
        api_key=args.api_key,
        client_id=args.client_id,
        min_confidence=args.min_confidence,
        near_cache=args.near_cache,
    )
    return ServerHints(client, options=prompt_options(args), deadline_ms=deadline_ms)


def schedule_for(args: TrainArgs, seed: int) -> HintSchedule:
    config = ScheduleConfig(
        kind=args.schedule,
        cadence=args.cadence,
        every=args.hint_every,
        every_max=max(args.hint_every_max, args.hint_every),
        window=args.success_window,
        threshold=args.uncertainty_threshold,
        budget=args.uncertainty_budget,
        probability=args.hint_probability,
        withdraw=parse_withdraw(args.hint_withdraw),
    )
    return HintSchedule(config, len(domain_of(args).actions), seed)


def hinted(
    args: TrainArgs, venv: Any, provider: HintProvider, schedule: HintSchedule
) -> HintObservation:
    """``venv`` with ``provider``'s hints in its observations, as ``args`` ask for them."""
    from rl_trainer.core.wrappers import HintObservation

    return HintObservation(
        venv,
        provider,
        hint_every=args.hint_every,
        history=args.history,
        encoding=args.hint_encoding,
        mode=args.hint_mode,
        domain=domain_of(args),
        schedule=schedule,
    )


def evaluation_for(args: TrainArgs, model: Any) -> PolicyEvaluation | None:
    """The evaluation at matched frames of an SB3 model (None for our REINFORCE and masked
    DQN, or with --eval-episodes 0 or --eval-every 0) on the held-out levels: with the
    hints withheld, and shown too for a cheap source. A baseline gets it too, without hints:
    its figures are the ones a hinted agent's are compared with."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    from rl_trainer.algos.evaluation import (
        EVAL_TORCH_SEED,
        PolicyEvaluation,
        View,
        WithheldHints,
        default_every,
        seeded_factories,
    )
    from rl_trainer.algos.masked_dqn import MaskedDQN
    from rl_trainer.algos.reinforce import Reinforce

    every = default_every(args.frames) if args.eval_every is None else args.eval_every
    if isinstance(model, Reinforce | MaskedDQN) or args.eval_episodes <= 0 or every <= 0:
        return None
    domain = domain_of(args)
    options = domain.options_from(args)

    def levels(oracle: bool) -> Any:
        make = functools.partial(_make_env, domain.name, args.env, oracle, options)
        return DummyVecEnv(seeded_factories(make, args.eval_episodes))

    def withheld() -> Any:
        venv = levels(oracle=False)
        if args.hints == "none":
            return venv
        return WithheldHints(venv, domain.hint_encoder(args.hint_encoding))

    def shown() -> Any:
        provider = provider_for(args, EVAL_TORCH_SEED, None)
        assert provider is not None
        # The hints as training gave them at its start: no withdrawal.
        schedule = schedule_for(replace(args, hint_withdraw=None), EVAL_TORCH_SEED)
        if schedule.needs_policy:
            schedule.set_policy(sb3_policy_entropy(model))
        return hinted(args, levels(oracle=provider.needs_oracle), provider, schedule)

    views: dict[View, Any] = {"withheld": withheld}
    if args.hints in CHEAP_SOURCES:
        views["hinted"] = shown
    return PolicyEvaluation(
        views,
        every,
        args.eval_episodes,
        masked=domain.has_action_masks,
        greedy=args.eval_greedy,
    )
