"""The algorithms a run trains, built from its settings: SB3's PPO, A2C and DQN (with the
hint-use modes' policies and losses), sb3-contrib's MaskablePPO, our masked DQN and
REINFORCE."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rl_trainer.algos.hint_use import LLM4TEACH, KickstartSchedule
from rl_trainer.resolution import domain_of
from rl_trainer.train import TrainArgs


def build_model(args: TrainArgs, venv: Any, seed: int, tb_dir: Path) -> Any:
    from stable_baselines3 import A2C, DQN, PPO
    from stable_baselines3.common.policies import MultiInputActorCriticPolicy

    from rl_trainer.algos.reinforce import Reinforce

    domain = domain_of(args)
    features = domain.features_extractor()
    if domain.has_action_masks:
        return build_masked_model(args, venv, seed, tb_dir, features)
    if args.algo == "reinforce":
        if args.hint_input != "flat":
            raise ValueError("--hint-input embedding is for ppo, a2c and dqn")
        return Reinforce(venv, seed=seed, features_extractor=features)
    policy_kwargs: dict[str, Any] = {
        "features_extractor_class": features,
        "normalize_images": False,
    }
    if args.net_arch is not None:
        policy_kwargs["net_arch"] = list(args.net_arch)
    if args.hint_input != "flat":
        if args.hint_input not in domain.hint_inputs:
            raise ValueError(f"--hint-input {args.hint_input} is not one of {domain.name}'s")
        policy_kwargs["features_extractor_kwargs"] = {"hint_input": args.hint_input}
    common = sb3_common(seed, tb_dir)
    if args.algo == "ppo":
        algo, policy, extra = with_hint_use(args, PPO, MultiInputActorCriticPolicy, policy_kwargs)
        return algo(
            policy, venv, **ppo_settings(args), policy_kwargs=policy_kwargs, **extra, **common
        )
    if args.algo == "a2c":
        algo, policy, extra = with_hint_use(args, A2C, MultiInputActorCriticPolicy, policy_kwargs)
        return algo(
            policy,
            venv,
            n_steps=8,
            learning_rate=args.learning_rate or 7e-4,
            ent_coef=args.ent_coef,
            policy_kwargs=policy_kwargs,
            **extra,
            **common,
        )
    return DQN(
        "MultiInputPolicy",
        venv,
        buffer_size=100_000,
        learning_starts=min(1_000, args.frames // 10),  # short runs update too
        train_freq=4,
        target_update_interval=1_000,
        exploration_fraction=0.3,
        learning_rate=args.learning_rate or 2.5e-4,
        policy_kwargs=policy_kwargs,
        **common,
    )


def sb3_common(seed: int, tb_dir: Path) -> dict[str, Any]:
    """Every SB3 algorithm's: the seed, quiet, TensorBoard's folder, the CPU."""
    return {"seed": seed, "verbose": 0, "tensorboard_log": str(tb_dir), "device": "cpu"}


def ppo_settings(args: TrainArgs) -> dict[str, Any]:
    """PPO's settings, MaskablePPO's too."""
    return {
        "n_steps": args.ppo_steps,
        "batch_size": 256,
        "n_epochs": 4,
        "learning_rate": args.learning_rate or 2.5e-4,
        "ent_coef": args.ent_coef,
        "clip_range": 0.2,
        "gae_lambda": 0.95,
    }


def with_hint_use(
    args: TrainArgs, algo: type[Any], policy: type[Any], policy_kwargs: dict[str, Any]
) -> tuple[type[Any], Any, dict[str, Any]]:
    """The algorithm class, the policy and the algorithm's extra arguments for
    ``--hint-use``; a prior's settings go into ``policy_kwargs``."""
    from rl_trainer.algos.hint_use import kickstart_class, prior_policy_class

    n_actions = len(domain_of(args).actions)
    if args.hints == "none" or args.hint_use == "observation":
        return algo, "MultiInputPolicy", {}
    extra: dict[str, Any] = {}
    if args.hint_use in ("kickstart", "prior+kickstart"):
        algo = kickstart_class(algo)
        extra = {
            "kickstart": kickstart_schedule(args),
            "n_hint_actions": n_actions,
            "teacher": args.kickstart_teacher,
        }
    if args.hint_use in ("prior", "prior+kickstart"):
        policy_kwargs |= {
            "n_actions": n_actions,
            "follow": args.prior_follow,
            "speed": args.prior_speed,
            "gate": args.prior_gate,
            "floor": args.prior_floor,
        }
        return algo, prior_policy_class(policy), extra
    return algo, "MultiInputPolicy", extra


def kickstart_schedule(args: TrainArgs) -> KickstartSchedule:
    if args.kickstart_preset == "llm4teach":
        return LLM4TEACH
    return KickstartSchedule(
        weight=args.kickstart_weight, decay=args.kickstart_decay, floor=args.kickstart_floor
    )


def build_masked_model(
    args: TrainArgs, venv: Any, seed: int, tb_dir: Path, features: type[Any]
) -> Any:
    """The algorithms that never choose a masked action: our DQN, MaskablePPO, REINFORCE."""
    if args.algo == "dqn":
        from rl_trainer.algos.masked_dqn import DQNConfig, MaskedDQN

        config = DQNConfig(
            hidden=tuple(args.dqn_hidden),
            learning_rate=args.dqn_lr,
            learning_starts=min(1_000, args.frames // 10),  # short runs update too
        )
        return MaskedDQN(venv, seed=seed, config=config, leave_out=domain_of(args).wire_only_keys)
    if args.algo == "ppo":
        from sb3_contrib import MaskablePPO
        from sb3_contrib.common.maskable.policies import MaskableMultiInputActorCriticPolicy

        policy_kwargs: dict[str, Any] = {"features_extractor_class": features}
        if args.net_arch is not None:
            policy_kwargs["net_arch"] = list(args.net_arch)
        algo, policy, extra = with_hint_use(
            args, MaskablePPO, MaskableMultiInputActorCriticPolicy, policy_kwargs
        )
        return algo(
            policy,
            venv,
            **ppo_settings(args),
            policy_kwargs=policy_kwargs,
            **extra,
            **sb3_common(seed, tb_dir),
        )
    if args.algo == "reinforce":
        from rl_trainer.algos.reinforce import Reinforce

        return Reinforce(venv, seed=seed, features_extractor=features, masked=True)
    raise ValueError(
        f"--algo {args.algo} does not mask actions; domain {args.domain} needs dqn, ppo "
        "or reinforce"
    )
