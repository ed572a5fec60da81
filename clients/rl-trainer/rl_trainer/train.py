"""One training run per seed: env, hint source, wrapper, algorithm, logs and summary."""

from __future__ import annotations

import contextlib
import functools
import json
import logging
import platform
import sys
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
import tyro

from hintrl_schemas import DOMAINS, Prompting
from hintrl_schemas.base import MAX_DEADLINE_MS
from rl_trainer.algos.hint_use import (
    LLM4TEACH,
    Gate,
    HintUse,
    KickstartSchedule,
    check_hint_use,
    hint_modules,
)
from rl_trainer.config import with_domain_options
from rl_trainer.core.client import ClientStats, HintClient
from rl_trainer.core.hint_quality import SAMPLE as quality_sample
from rl_trainer.core.hint_sources import (
    HintProvider,
    NoisyOracleHints,
    OracleHints,
    RandomHints,
    ServerHints,
)
from rl_trainer.core.ledger import ledger
from rl_trainer.core.local_server import local_hint_server, local_server_args
from rl_trainer.core.schedule import (
    Cadence,
    HintSchedule,
    ScheduleConfig,
    ScheduleKind,
    parse_withdraw,
    sb3_policy_entropy,
)
from rl_trainer.core.warm_up import (
    DEFAULT_DEADLINE_MS,
    WarmUp,
    choose_deadline_ms,
    warm_up,
)
from rl_trainer.domains import DEFAULT_DOMAIN, TrainerDomain, domain_for_env, get_domain
from rl_trainer.domains.base import wire_request
from rl_trainer.running import checkpoints, threads
from rl_trainer.running.runlog import EpisodeLog, summarize

if TYPE_CHECKING:
    from rl_trainer.algos.evaluation import PolicyEvaluation

log = logging.getLogger(__name__)

Algo = Literal["ppo", "a2c", "dqn", "reinforce"]
ServerURLs = str | tuple[str, ...] | None
"""One hint server's URL, several (round robin), or none."""
POLICY_FILE = "policy.pt"
"""The masked DQN's greedy policy, in its run's folder (``GreedyPolicy.load``)."""
Hints = Literal["none", "oracle", "random", "noisy", "llm"]
CHEAP_SOURCES = ("oracle", "noisy", "random")
"""Hint sources cheap enough to evaluate with the hints shown as well as withheld."""


@dataclass
class TrainArgs:
    """Train agents on a domain's env (Minigrid/BabyAI by default), with hints as soft
    observations."""

    domain: str | None = None
    """The domain (rl_trainer.domains); unset: the one whose envs include --env, and
    minigrid when --env is unset too."""
    env: str | None = None
    """An env id of the domain, e.g. a Minigrid or BabyAI id; unset: the domain's default
    (BabyAI-GoToObj-v0 for minigrid)."""
    algo: Algo = "ppo"
    """ppo, a2c or dqn (stable-baselines3), or reinforce (ours, with a learned baseline).
    For a domain with action masks (tictactoe), dqn is our masked DQN
    (rl_trainer.algos.masked_dqn), ppo is sb3-contrib's MaskablePPO and reinforce samples legal
    actions only; a2c does not mask, so it is refused there."""
    hints: Hints = "none"
    """none (the baseline), oracle (the domain's expert: the BabyAI bot for minigrid),
    random, noisy (the oracle, wrong with probability --noise) or llm (the hint server)."""
    hint_every: int = 1
    """k: a hint is asked for at every k-th step of an episode; neutral in between."""
    schedule: ScheduleKind = "fixed"
    """When hints are asked for (docs/scheduling.md): fixed (every --hint-every steps),
    progress (the cadence lengthens from --hint-every to --hint-every-max as the rolling
    success rate rises) or uncertainty (only where the policy's action entropy on the
    neutral-hint observation is above --uncertainty-threshold; ppo and a2c)."""
    cadence: Cadence = "episode"
    """episode (the thesis's): every k-th step of each env's own episode; aligned: every
    env at the same vector steps, so k=5 makes one call every 5 vector steps."""
    hint_every_max: int = 20
    """progress: the cadence at a rolling success rate of 1."""
    success_window: int = 100
    """progress: episodes in the rolling success rate."""
    uncertainty_threshold: float = 0.5
    """uncertainty: ask when the entropy is above this share of its largest, log |A|."""
    uncertainty_budget: float | None = None
    """uncertainty: ask for about this share of the due hints instead, the most uncertain
    ones (the threshold becomes the running quantile of recent entropies that asks that
    share); --uncertainty-threshold is then unused."""
    hint_probability: float = 1.0
    """A due hint is given only with this probability (the thesis: 0.5 for LLM runs). Below 1
    it is hint dropout: the policy meets the hint-free view all along, with every hint-use."""
    hint_withdraw: str | None = None
    """Withdrawal, A:B (shares of --frames, e.g. 0.25:0.75): the chance that a due hint is
    given falls linearly from 1 at A to 0 at B, and after B the agent trains without hints;
    with every hint-use. Unset: hints to the end."""
    history: int = 4
    """p: the last p actions go into each hint request."""
    hint_encoding: str = "onehot"
    """How the hint enters the observation (thesis Figure 5.7): onehot or index, or one of
    the domain's own (dond: structured, the act, proposal and confidence); checked against
    the domain's hint encoders."""
    hint_mode: Literal["neutral", "hold"] = "neutral"
    """Between queries: the neutral hint (the thesis), or hold the last one."""
    hint_use: HintUse = "observation"
    """How the agent takes a hint (rl_trainer.algos.hint_use): observation (the thesis's: in the
    observation only), prior (also a learned trust g(s) added to the hinted action's logit)
    or kickstart (also a decaying cross-entropy towards the hinted action, on the state with
    the hint withheld), or prior+kickstart (both); all but observation for ppo and a2c
    (MaskablePPO too), with the onehot or index encoding."""
    prior_follow: float = 0.5
    """prior: the probability with which the first, uniform policy takes an available hint."""
    prior_speed: float = 50.0
    """prior: the trust is g0 + speed·w, so that Adam moves it speed times faster than one
    ordinary weight and a bad source can be unlearnt within a short budget."""
    prior_gate: Gate = "scalar"
    """prior: scalar (one trust for every state) or state (plus a linear gate on the actor's
    latent)."""
    prior_decay: float = 0.0
    """prior: the trust's head start g0 falls linearly to 0 over this share of --frames
    counted in hinted steps (where a hint was shown), leaving the trust the source earned
    (speed·w); 0: the head start stays. 0 by default, since the prior is for a source whose
    hints were measured: with such a source a decay never did better, and on UnlockPickup
    0.1 lost the oracle; 0.1 cuts a bad source's cost (docs/hint-use.md, "The default")."""
    prior_floor: float | None = None
    """prior: the least the trust may be (0: a source learnt to be useless is ignored, never
    followed against); unset: none, the trust may go below 0."""
    kickstart_weight: float = 1.0
    """kickstart: the cross-entropy's weight λ0 at the first update."""
    kickstart_decay: float = 0.5
    """kickstart: the share of --frames over which the weight falls linearly to its floor."""
    kickstart_floor: float = 0.0
    """kickstart: the least weight, kept after the fall."""
    kickstart_teacher: Literal["hint", "self"] = "hint"
    """kickstart: what the hint-free policy learns from: hint (a cross-entropy towards the
    hinted action) or self (towards the agent's own hinted policy, held fixed:
    self-distillation, which weighs the hint by what following it returned)."""
    kickstart_preset: Literal["llm4teach"] | None = None
    """kickstart: a named schedule instead of --kickstart-weight/-decay/-floor; llm4teach:
    weight 10 falling to a floor of 0.1 over the budget (LLM4Teach's start and floor)."""
    eval_every: int | None = None
    """Frames between two evaluations of the policy on held-out levels (the same for every
    run): hints withheld, sampling (the headline) and greedy, and hints shown for oracle,
    noisy and random sources (summary.json's evaluation; rl_trainer.algos.evaluation). Unset: a
    tenth of --frames; 0: none. ppo, a2c and dqn (MaskablePPO too). At the defaults it cost
    10% of a 100,000-frame PickupLoc baseline's wall time on a 2-core machine, and about 14%
    of an oracle-hinted run's (its hinted view, which runs the bot at every step, at every
    second point); less for longer runs, since its cost is per point."""
    eval_episodes: int = 32
    """Episodes per evaluation and view (0: no evaluation)."""
    eval_greedy: Literal["final", "every", "never"] = "final"
    """When the greedy figure is also taken: at the last point (a looping greedy policy
    plays each episode to its step limit: the costliest figure), at every point, or never."""
    noise: float = 0.2
    """q for --hints noisy."""
    hint_quality: bool = True
    """Count how many shown hints matched the oracle, beside always its most common action
    (summary.json's hint_quality). The agent never sees the oracle. For LLM and random hints
    the count is of a sample: the hints shown in a share of the episodes
    (--hint-quality-sample), drawn at each reset; Minigrid's bot plans at every step of
    those episodes only. Oracle and noisy hints compare every hint. --no-hint-quality skips
    it."""
    hint_quality_sample: float = quality_sample
    """The share of episodes whose hints --hint-quality compares, for LLM and random hints
    (1: every hint, at the bot's cost at every step: about a fifth of an LLM-hinted run's
    frames/s)."""
    hint_input: Literal["flat", "embedding"] = "flat"
    """Minigrid's network: flat (the hint's encoding and the availability bit, concatenated)
    or embedding (the thesis's: a learned 32-d hint and 16-d availability embedding, zeros
    when no hint is shown, concatenated after the CNN); ppo, a2c and dqn."""
    self_play_every: int = 500
    """Games between two refreshes of the self-play opponent (--opponent self)."""
    dqn_hidden: tuple[int, ...] = (128,)
    """The masked DQN's hidden layers (the thesis: 128; its code: 64 32)."""
    dqn_lr: float = 5e-5
    """The masked DQN's Adam learning rate (the thesis: 5e-5; its code: 1e-4)."""
    ppo_steps: int = 128
    """PPO's steps per env per update (the thesis's torch-ac: 256, with 32 envs)."""
    learning_rate: float | None = None
    """ppo (MaskablePPO too), a2c and dqn; unset: 2.5e-4 (ppo, dqn), 7e-4 (a2c). The thesis:
    1e-4 for GoToObj and OpenDoor, 5e-4 for PickupLoc, 3e-4 for DoND."""
    net_arch: tuple[int, ...] | None = None
    """ppo and a2c (MaskablePPO too): the policy's and the value's hidden layers; unset:
    SB3's (64, 64). The thesis's DoND network: one layer of 64."""
    ent_coef: float = 0.01
    """ppo and a2c's entropy bonus (the thesis: 0.01, and 0.015 for PickupLoc)."""
    metrics_window: int = 100
    """Episodes in the rolling success of summary.json; thresholds count only once a full
    window is done (the thesis: 1,000)."""
    frames: int = 50_000
    """Environment frames per run (all envs together)."""
    seeds: tuple[int, ...] = (0,)
    """One run per seed."""
    n_envs: int = 8
    """Environments stepped together (one batched hint request per step for those due)."""
    vec: Literal["dummy", "subproc"] = "dummy"
    """DummyVecEnv (one process) or SubprocVecEnv (one process per env)."""
    server: Annotated[tuple[str, ...], tyro.conf.UseAppendAction] = ()
    """Hint server URL for --hints llm; repeat it (--server A --server B) to spread calls
    round robin over several, each behind its own breaker; unset starts a local one on its
    defaults."""
    near_cache: int = 65_536
    """Hints the client keeps in its near cache, keyed on the server's cache key (0: none):
    a state seen before costs no round trip."""
    price_per_mtok: float = 0.0
    """A hosted endpoint's price per million tokens, for the ledger's estimated cost."""
    backend: str | None = None
    """The local server's backend (unset: the embedded model)."""
    adapter: Path | None = None
    """The local server's LoRA adapter (``hint-tune train``'s folder, served merged); ask
    with the options it was trained for (--encoding, --prompting, --abstraction)."""
    student: bool = False
    """Serve LLM hints through the local server's student: a small network the
    server trains online on the model's answers answers its cache misses at once, while the
    model labels states in the background; a miss the student is unsure of is neutral
    (reason unsure). The ledger counts its hints as student, and summary.json's student has
    the server's figures (how often the student agreed with the model). For the server the
    trainer starts (--hints llm without --server): a server of one's own is given HINT_STUDENT=1
    by whoever runs it."""
    student_min_confidence: float | None = None
    """--student: the confidence (its top action's probability, 0 to 1) below which the
    student does not answer; unset: the server's default (0.6)."""
    api_key: str | None = None
    """The server's API key, if it has one."""
    client_id: str | None = None
    """Sent as X-Client-Id, so a shared server can tell trainers apart."""
    deadline_ms: int | None = None
    """Per hint request, in ms. Unset: with a local server, 3x its warm-up batch's latency
    (2,500 to 30,000; rl_trainer.core.warm_up), else 2,500."""
    encoding: str | None = None
    """How the server writes the state into the prompt (thesis Table 5.2), one of the run's
    domain's encodings (its ``Encoding`` enumeration in
    ``hintrl_schemas/domains/<domain>.py``, or ``GET /ui/domains``; e.g. minigrid: relative,
    tictactoe: matrix_numeric, dond: fields); unset: the server's default for the domain.
    So are the next two."""
    prompting: Prompting | None = None
    abstraction: str | None = None
    """What the model answers with (thesis Table 5.3), one of the domain's abstractions (its
    ``Abstraction`` enumeration, as for ``encoding``); always mapped to an action."""
    out: Path = Path("runs")
    """Each run gets a folder under it."""
    checkpoint_every: int | None = None
    """Frames between two checkpoints of a run (in its folder's checkpoints/, the last two
    kept), so that a run killed at any moment loses at most this many frames of work
    (rl_trainer.running.checkpoints). Unset: by budget, none below 100,000 frames (such a run
    is minutes to redo), else every 5% of the frames or every 50,000 frames if sooner (a
    twentieth of the run, at most about a minute of CPU training, lost); 0: none."""
    resume: bool = False
    """Continue the run in its folder from its newest checkpoint (same settings; the
    episodes after the checkpoint are dropped from episodes.csv and played again); a run
    that finished with these settings is left as it is; otherwise it starts afresh, saying
    why. A run starting afresh moves an earlier run's checkpoints to checkpoints.stale/.
    A checkpoint unpickles (SB3's zip and buffers do): resume only runs of your own.
    SB3's TensorBoard events logged after the checkpoint stay in its log (ours drop them)."""
    name: str | None = None
    """The method's label in reports (default: from the hint settings)."""
    torch_threads: int | None = None
    """Torch's CPU threads in each run's process; unset: one for a run of its own (it cannot
    know how many other trainers share the cores; rl_trainer.running.threads.STANDALONE), and in a
    sweep the cores divided among its processes (plus a local hint server when it starts
    one); 0: torch's default, one per core."""
    progress: bool = True
    """Show a progress bar."""
    plot: bool = True
    """Write learning_curve.png in each run's folder."""
    json: bool = False
    """At the end, print each run's summary.json (and the hint quality in words) instead of
    the table."""


if not TYPE_CHECKING:  # the type checker knows the core's fields only: see train_args
    TrainArgs = with_domain_options(TrainArgs)


def train_args(**settings: Any) -> TrainArgs:
    """``TrainArgs`` with any of the registered domains' options among ``settings``
    (``rl_trainer.config``), which its static type does not list."""
    return TrainArgs(**settings)


def resolved(args: TrainArgs) -> TrainArgs:
    """``args`` with the domain and the env filled in."""
    if args.domain is not None:
        domain = get_domain(args.domain)
    elif args.env is not None:
        domain = domain_for_env(args.env)
    else:
        domain = get_domain(DEFAULT_DOMAIN)
    if args.hint_encoding not in domain.hint_encoders:
        known = ", ".join(domain.hint_encoders)
        raise ValueError(
            f"domain {domain.name} has no hint encoding {args.hint_encoding!r} (known: {known})"
        )
    check_prompt_options(args, domain.name)
    check_hint_use(
        args.hint_use,
        args.algo,
        args.hint_encoding,
        args.hints,
        follow=args.prior_follow,
        kickstart_weight=args.kickstart_weight,
        kickstart_decay=args.kickstart_decay,
        prior_decay=args.prior_decay,
    )
    return replace(args, domain=domain.name, env=args.env or domain.default_env)


def check_prompt_options(args: TrainArgs, domain: str) -> None:
    """Refuse, before a run starts, an encoding or abstraction the domain's server would
    answer with a 422 on every hint."""
    spec = DOMAINS[domain]
    for option, value, known in (
        ("encoding", args.encoding, spec.encodings),
        ("abstraction", args.abstraction, spec.abstractions),
    ):
        if value is not None and value not in known:
            raise ValueError(
                f"domain {domain} has no {option} {value!r} (known: {', '.join(known)})"
            )


def domain_of(args: TrainArgs) -> TrainerDomain:
    return get_domain(resolved(args).domain or DEFAULT_DOMAIN)


@dataclass(frozen=True)
class RunResult:
    run_dir: Path
    summary: dict[str, Any] = field(default_factory=dict)
    wall_s: float | None = None
    """The run's wall time, from its envs' creation to its summary."""
    client: ClientStats | None = None
    """The hint client's counts (LLM runs), for the run's printed summary."""
    warm_up: WarmUp | None = None
    """The local server's warm-up batch, when the run started one."""


def method_label(args: TrainArgs) -> str:
    if args.name:
        return args.name
    label = "baseline" if args.hints == "none" else f"{args.hints} f={args.hint_every}"
    if args.hints != "none":
        label += "" if args.schedule == "fixed" else f" {args.schedule}"
        label += " aligned" if args.cadence == "aligned" else ""
        label += "" if args.hint_probability == 1 else f" p={args.hint_probability}"
    if args.hints == "noisy":
        label += f" q={args.noise}"
    if args.hints != "none" and args.hint_encoding != "onehot":
        label += f" {args.hint_encoding}"
    if args.hints != "none" and args.hint_use != "observation":
        label += f" {args.hint_use}"
        if args.hint_use.startswith("prior") and args.prior_decay > 0:
            label += f" d={args.prior_decay:g}"
        if args.hint_use.startswith("prior") and args.prior_floor is not None:
            label += f" floor={args.prior_floor:g}"
    if args.student:  # another hint source: its runs must not share a folder with the LLM's
        label += " student"
        if args.student_min_confidence is not None:
            label += f" c={args.student_min_confidence}"
    domain = domain_of(args)
    return label + domain.method_label(domain.options_from(args))


def opponent_of(args: TrainArgs) -> str | None:
    """A two-player game's opponent (its domain's ``opponent`` option); None otherwise."""
    opponent = getattr(domain_of(args).options_from(args), "opponent", None)
    return None if opponent is None else str(opponent)


def has_opponent(args: TrainArgs) -> bool:
    return opponent_of(args) is not None


def env_label(args: TrainArgs) -> str:
    """The env id, and the opponent where the domain has one: runs group by it."""
    env = str(resolved(args).env)
    return f"{env}-vs-{opponent_of(args)}" if has_opponent(args) else env


def run_dir_for(args: TrainArgs, seed: int) -> Path:
    slug = method_label(args).replace(" ", "_").replace("=", "").replace("+", "")
    return args.out / env_label(args) / f"{args.algo}-{slug}" / f"seed{seed}"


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


def server_urls(args: TrainArgs) -> tuple[str, ...]:
    """The servers named, as a tuple (a sweep's YAML or override may give one string)."""
    given: Any = args.server
    if not given:
        return ()
    return (given,) if isinstance(given, str) else tuple(given)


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


def prompt_options(args: TrainArgs) -> dict[str, str]:
    """The prompt options the user set; the server's domain defaults apply to the rest."""
    given = {  # a sweep's YAML gives plain strings
        "encoding": args.encoding,
        "prompting": None if args.prompting is None else Prompting(args.prompting).value,
        "abstraction": args.abstraction,
    }
    return {k: v for k, v in given.items() if v is not None}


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
    common: dict[str, Any] = {"seed": seed, "verbose": 0, "tensorboard_log": str(tb_dir)}
    common["device"] = "cpu"
    if args.algo == "ppo":
        algo, policy, extra = with_hint_use(args, PPO, MultiInputActorCriticPolicy, policy_kwargs)
        return algo(
            policy,
            venv,
            n_steps=args.ppo_steps,
            batch_size=256,
            n_epochs=4,
            learning_rate=args.learning_rate or 2.5e-4,
            ent_coef=args.ent_coef,
            clip_range=0.2,
            gae_lambda=0.95,
            policy_kwargs=policy_kwargs,
            **extra,
            **common,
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
            n_steps=128,
            batch_size=256,
            n_epochs=4,
            learning_rate=args.learning_rate or 2.5e-4,
            ent_coef=args.ent_coef,
            policy_kwargs=policy_kwargs,
            **extra,
            seed=seed,
            verbose=0,
            tensorboard_log=str(tb_dir),
            device="cpu",
        )
    if args.algo == "reinforce":
        from rl_trainer.algos.reinforce import Reinforce

        return Reinforce(venv, seed=seed, features_extractor=features, masked=True)
    raise ValueError(
        f"--algo {args.algo} does not mask actions; domain {args.domain} needs dqn, ppo "
        "or reinforce"
    )


def starts_local_server(args: TrainArgs) -> bool:
    return args.hints == "llm" and not server_urls(args)


@contextlib.contextmanager
def hint_server_for(args: TrainArgs, *, torch_threads: int | None = None) -> Iterator[ServerURLs]:
    """The URL(s) LLM hints come from: the given ones, or a local server for this block,
    with ``torch_threads`` (its share of the cores) when given."""
    if args.hints != "llm":
        yield None
    elif server_urls(args):
        urls = server_urls(args)
        yield urls[0] if len(urls) == 1 else urls
    else:
        flags = local_server_args(
            args.backend,
            torch_threads,
            args.adapter,
            student=args.student,
            student_min_confidence=args.student_min_confidence,
        )
        with local_hint_server(flags) as url:
            yield url


def train(args: TrainArgs) -> list[RunResult]:
    args = resolved(args)
    # The trainer and its own local server compute at the same time: hints the trainer
    # stopped waiting for still finish on the server and fill its cache.
    processes = 2 if starts_local_server(args) else 1
    if args.torch_threads is None:
        args = replace(args, torch_threads=threads.STANDALONE)
    with hint_server_for(args, torch_threads=threads.share(processes)) as url:
        warm: WarmUp | None = None
        if starts_local_server(args):
            assert isinstance(url, str)
            args, warm = warmed_up(args, url)
            print(warm.describe(), file=sys.stderr)
        return [replace(run_one(args, seed, url), warm_up=warm) for seed in args.seeds]


def run_one(args: TrainArgs, seed: int, server_url: ServerURLs) -> RunResult:
    from stable_baselines3.common.vec_env import VecMonitor

    from rl_trainer.core.wrappers import HintObservation

    args = resolved(args)
    torch_threads = threads.STANDALONE if args.torch_threads is None else args.torch_threads
    args = replace(args, torch_threads=torch_threads)
    threads.use_threads(torch_threads)  # before any model exists
    run_dir = run_dir_for(args, seed)
    run_dir.mkdir(parents=True, exist_ok=True)
    config = run_config(args, seed)
    resume_from: checkpoints.Checkpoint | None = None
    if args.resume:
        finished, how = finished_run(run_dir, config)
        if finished is not None:  # resuming a finished run: nothing to train, nothing to lose
            print(f"{run_dir}: finished already, nothing to resume{how}", file=sys.stderr)
            return RunResult(run_dir, finished, 0.0, None)
        resume_from, how = checkpoints.resumable(run_dir, config, default_settings())
        print(f"{run_dir}: {how}", file=sys.stderr)
    # A summary means a finished run: one left by an earlier budget goes before the new
    # episodes.csv replaces that run's episodes (without --resume, as asked).
    (run_dir / "summary.json").unlink(missing_ok=True)
    if resume_from is None:
        # An earlier run's must not mix in; kept aside, not deleted (a mistyped flag on
        # --resume must not cost a long run its checkpoints).
        checkpoints.set_aside(run_dir)
    (run_dir / "config.json").write_text(json.dumps(config, indent=2, default=str) + "\n")

    started = time.perf_counter()
    provider = provider_for(args, seed, server_url)
    oracle = provider is not None and (provider.needs_oracle or args.hint_quality)
    # Only the count needs it: a sample of the episodes (rl_trainer.core.hint_quality).
    sample = 1.0 if provider is None or provider.needs_oracle else args.hint_quality_sample
    venv = make_vec_env(args, seed, oracle=oracle, oracle_sample=sample)
    hinted: HintObservation | None = None
    schedule = schedule_for(args, seed)
    if provider is not None:
        venv = hinted = HintObservation(
            venv,
            provider,
            hint_every=args.hint_every,
            history=args.history,
            encoding=args.hint_encoding,
            mode=args.hint_mode,
            domain=domain_of(args),
            schedule=schedule,
        )
    venv = VecMonitor(venv)
    keep = None if resume_from is None else resume_from.episodes
    episodes = EpisodeLog(run_dir / "episodes.csv", keep=keep)
    resumed = [] if resume_from is None else [*resume_from.resumed_from, resume_from.frames]
    try:
        model = build_model(args, venv, seed, run_dir / "tb")
        if resume_from is not None:
            model = checkpoints.restored_model(model, resume_from, venv)
        if hinted is not None and schedule.needs_policy:
            schedule.set_policy(sb3_policy_entropy(model))
        evaluation = evaluation_for(args, model)
        parts = {"hints": hinted, "provider": provider, "evaluation": evaluation}
        stateful = {k: v for k, v in parts.items() if isinstance(v, checkpoints.Stateful)}
        every = checkpoints.every_for(args.checkpoint_every, args.frames)
        run = checkpoints.RunCheckpoints(run_dir, every, episodes, stateful, config, resumed)
        if resume_from is not None:
            run.restore(resume_from, venv, seed)
        extra: list[Any] = [] if evaluation is None else [evaluation]
        if hinted is not None and schedule.config.withdraw is not None:
            from rl_trainer.algos.callbacks import HintProgress

            extra.append(HintProgress(schedule, args.frames))
        _learn(model, args, episodes, run_dir, extra, run, None if hinted is None else schedule)
        from rl_trainer.algos.masked_dqn import MaskedDQN

        if isinstance(model, MaskedDQN):  # its greedy policy: a reference for hint-eval
            model.save(run_dir / POLICY_FILE)
    finally:
        episodes.close()
        venv.close()
    summary = {"run": str(run_dir), "method": config["method"], "env": args.env}
    # The run's full settings, so that a committed summary says how it was made (results/
    # keeps summaries and episodes only) and a report need not parse method labels.
    summary["config"] = config
    summary["domain"] = args.domain
    if has_opponent(args):
        summary["opponent"] = opponent_of(args)
    summary["torch_threads"] = threads.current()  # what the run really used
    summary |= {"algo": args.algo, "seed": seed, "frames": args.frames}
    summary["resumed_from"] = resumed  # the checkpoints' frames, one per resumption
    summary |= summarize(episodes.episodes, args.metrics_window)
    if args.hints != "none":
        summary["hint_use"] = args.hint_use
        policy = getattr(model, "policy", None)  # our REINFORCE and masked DQN have none
        summary |= {"hint_prior": trust} if (trust := hint_modules(policy)) else {}
    if evaluation is not None:
        summary["evaluation"] = evaluation.summary()
    if hinted is not None:
        summary["hint_unavailable"] = dict(sorted(hinted.unavailable.items()))
        summary["schedule"] = schedule.summary()
        if args.hint_quality:
            summary["hint_quality"] = hinted.quality.summary(domain_of(args).actions)
    client_stats = provider.client.stats if isinstance(provider, ServerHints) else None
    if isinstance(provider, ServerHints):
        stats = provider.client.stats
        latency = stats.latency_ms or [0.0]
        summary["client"] = {
            "calls": stats.calls,
            "hints": stats.hints,
            "client_id": args.client_id,
            "fallbacks": dict(stats.fallbacks),
            "failures": dict(stats.failures),
            "late_calls": stats.late_calls,
            "sources": dict(stats.sources),
            "cache_hit_rate": round(stats.cache_hit_rate, 4),
            "near_hits": stats.near_hits,
            "near_hit_rate": round(stats.near_hit_rate, 4),
            "near_invalidations": stats.near_invalidations,
            "requests_sent": stats.sent,
            "failovers": stats.failovers,
            "latency_ms_p50": round(float(np.percentile(latency, 50)), 2),
            "latency_ms_p99": round(float(np.percentile(latency, 99)), 2),
        }
        # The server's student (issue 28), as it stands at the run's end: its figures are the
        # server's, over its life (a sweep's runs and seeds share it); None from an older
        # server or one that is gone.
        summary["student"] = provider.client.student_status()
        provider.client.close()
    if hinted is not None:
        summary["ledger"] = ledger(schedule, hinted.unavailable, client_stats, args.price_per_mtok)
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    checkpoints.clear(run_dir / checkpoints.FOLDER)  # a finished run resumes as finished
    if args.plot:
        from rl_trainer.reporting.report import plot_run

        plot_run(run_dir)
    return RunResult(run_dir, summary, time.perf_counter() - started, client_stats)


SECRET_SETTINGS = frozenset({"api_key"})
"""Settings no file may hold (config.json, summary.json and checkpoints are kept, and
summaries are committed)."""


def run_config(args: TrainArgs, seed: int) -> dict[str, Any]:
    """The run's settings as JSON's values, as config.json, summary.json and its checkpoints
    keep them: without ``SECRET_SETTINGS`` or any other secret (a pydantic ``SecretStr``)."""
    from pydantic import SecretStr

    args = resolved(args)
    settings = {
        k: v
        for k, v in asdict(replace(args, seeds=(seed,))).items()
        if k not in SECRET_SETTINGS and not isinstance(v, SecretStr)
    }
    config = {**settings, "out": str(args.out), "seed": seed, "method": method_label(args)}
    config["python"] = platform.python_version()
    plain: dict[str, Any] = json.loads(json.dumps(config, default=str))
    return plain


def default_settings() -> dict[str, Any]:
    """Every setting's default, as a run's config keeps it: what a run saved before a
    setting existed ran at."""
    return run_config(TrainArgs(), 0)


def finished_run(run_dir: Path, config: dict[str, Any]) -> tuple[dict[str, Any] | None, str]:
    """The summary of the run that finished in ``run_dir`` with ``config``'s settings, the
    notion of "finished" that ``--resume`` and a sweep share (``checkpoints.recorded``), and
    a note to print after it; ``checkpoints.OtherSettings`` (a usage error) when the
    folder's results are of other settings: nothing is touched."""
    summary, note = checkpoints.recorded(run_dir, config, default_settings())
    return summary, f" ({note})" if note else ""


def evaluation_for(args: TrainArgs, model: Any) -> PolicyEvaluation | None:
    """The evaluation at matched frames of an SB3 model (None for our REINFORCE and masked
    DQN, or with --eval-episodes 0 or --eval-every 0) on the held-out levels: with the
    hints withheld, and shown too for a cheap source. A baseline gets it too, without hints:
    its figures are the ones a hinted agent's are compared with."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    from rl_trainer.algos.evaluation import (
        EVAL_TORCH_SEED,
        POINTS,
        PolicyEvaluation,
        View,
        WithheldHints,
        seeded_factories,
    )
    from rl_trainer.algos.masked_dqn import MaskedDQN
    from rl_trainer.algos.reinforce import Reinforce
    from rl_trainer.core.wrappers import HintObservation

    every = args.frames // POINTS if args.eval_every is None else args.eval_every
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

    def hinted() -> Any:
        provider = provider_for(args, EVAL_TORCH_SEED, None)
        assert provider is not None
        # The hints as training gave them at its start: no withdrawal.
        schedule = schedule_for(replace(args, hint_withdraw=None), EVAL_TORCH_SEED)
        if schedule.needs_policy:
            schedule.set_policy(sb3_policy_entropy(model))
        return HintObservation(
            levels(oracle=provider.needs_oracle),
            provider,
            hint_every=args.hint_every,
            history=args.history,
            encoding=args.hint_encoding,
            mode=args.hint_mode,
            domain=domain,
            schedule=schedule,
        )

    views: dict[View, Any] = {"withheld": withheld}
    if args.hints in CHEAP_SOURCES:
        views["hinted"] = hinted
    return PolicyEvaluation(
        views,
        every,
        args.eval_episodes,
        masked=domain.has_action_masks,
        greedy=args.eval_greedy,
    )


def _learn(
    model: Any,
    args: TrainArgs,
    episodes: EpisodeLog,
    run_dir: Path,
    extra_callbacks: list[Any] | None = None,
    run: checkpoints.RunCheckpoints | None = None,
    schedule: HintSchedule | None = None,
) -> None:
    """Trains ``model`` up to ``args.frames`` frames, from its own count (a resumed model's
    goes on), taking ``run``'s checkpoints at the algorithm's boundaries; ``schedule`` is
    told the share of the budget done (SB3's algorithms: by ``HintProgress``, in
    ``extra_callbacks``)."""
    from rl_trainer.algos.masked_dqn import MaskedDQN
    from rl_trainer.algos.reinforce import Reinforce
    from rl_trainer.algos.self_play import SelfPlayCallback, SelfPlayRefresh

    self_play = opponent_of(args) == "self"
    if isinstance(model, Reinforce | MaskedDQN):
        from torch.utils.tensorboard import SummaryWriter
        from tqdm import tqdm

        start = model.num_timesteps
        # A resumed run hides the events its killed run logged after the checkpoint.
        writer = SummaryWriter(str(run_dir / "tb" / args.algo), purge_step=start or None)
        refresh = SelfPlayRefresh(model.env, model, args.self_play_every) if self_play else None
        if refresh is not None:
            refresh.on_step([])
        bar = tqdm(total=args.frames, initial=start, disable=not args.progress, unit="frames")
        with bar:

            def on_step(frames: int, infos: list[dict[str, Any]]) -> None:
                episodes.on_step(frames, infos)
                if schedule is not None:
                    schedule.progress = frames / max(args.frames, 1)
                if refresh is not None:
                    refresh.on_step(infos)
                bar.update(frames - bar.n)

            def on_update(scalars: dict[str, float]) -> None:
                for key, value in scalars.items():
                    writer.add_scalar(key, value, model.num_timesteps)

            def on_checkpoint(frames: int) -> None:
                if run is not None:
                    run.at_boundary(model)

            model.learn(
                args.frames, on_step=on_step, on_update=on_update, on_checkpoint=on_checkpoint
            )
        writer.close()
        return
    from rl_trainer.algos.callbacks import CheckpointRunCallback, EpisodeLogCallback

    callbacks: list[Any] = [EpisodeLogCallback(episodes), *(extra_callbacks or [])]
    if args.hints != "none" and args.hint_use.startswith("prior") and args.prior_decay > 0:
        from rl_trainer.algos.callbacks import PriorHeadStart

        callbacks.append(PriorHeadStart(args.prior_decay * args.frames))
    if self_play:
        callbacks.append(SelfPlayCallback(args.self_play_every))
    if run is not None:
        callbacks.append(CheckpointRunCallback(run))
    done = model.num_timesteps  # a resumed model's: SB3 counts the rest on from it
    model.learn(
        total_timesteps=args.frames - done,
        callback=callbacks,
        progress_bar=args.progress,
        tb_log_name=args.algo,
        reset_num_timesteps=done == 0,
    )


def warm_up_requests(args: TrainArgs) -> list[dict[str, Any]]:
    """The run's first hint batch: its first seed's first state in each of its envs."""
    domain = domain_of(args)
    venv = make_vec_env(replace(args, vec="dummy"), args.seeds[0], oracle=False)
    try:
        obs = venv.reset()
        infos = venv.reset_infos
    finally:
        venv.close()
    batch = {k: np.asarray(v) for k, v in obs.items()}
    return [
        wire_request(
            domain.name,
            domain.state_of(batch, i),
            domain.goal_of(infos[i]),
            options=prompt_options(args),
            deadline_ms=MAX_DEADLINE_MS,
        )
        for i in range(args.n_envs)
    ]


def warmed_up(args: TrainArgs, url: str) -> tuple[TrainArgs, WarmUp]:
    """``args`` with the deadline set from the warm-up batch (unless given), and the batch."""
    requests = warm_up_requests(args)
    latency = warm_up(url, requests, api_key=args.api_key)
    given = args.deadline_ms is not None
    deadline = args.deadline_ms if args.deadline_ms is not None else choose_deadline_ms(latency)
    return replace(args, deadline_ms=deadline), WarmUp(len(requests), latency, deadline, given)
