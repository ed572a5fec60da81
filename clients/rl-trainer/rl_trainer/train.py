"""``rl-trainer train``'s settings (``TrainArgs``); their resolution (the domain and env filled
in, choices checked) is ``rl_trainer.resolution``. A run is built from them by
``rl_trainer.running.run``; this module imports neither that nor the reporting, which build
on it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import tyro

from hintrl_schemas import Prompting
from rl_trainer.algos.hint_use import Gate, HintUse
from rl_trainer.config import with_domain_options
from rl_trainer.core.hint_quality import SAMPLE as quality_sample
from rl_trainer.core.hint_source_options import HintSourceOptions
from rl_trainer.core.schedule import Cadence, ScheduleKind

Algo = Literal["ppo", "a2c", "dqn", "reinforce"]
Hints = Literal["none", "oracle", "random", "noisy", "llm"]


@dataclass
class TrainArgs(HintSourceOptions):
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
    """prior: the trust's head start g0 falls linearly to 0 over this share of --frames (as
    --kickstart-decay's weight does), leaving the trust the source earned (speed·w); 0: the
    head start stays. 0 by default, since the prior is for a source whose hints were
    measured: with such a source a decay never did better, and on UnlockPickup 0.1 lost the
    oracle; 0.1 cuts a bad source's cost (docs/hint-use.md, "The default")."""
    prior_decay_unit: Literal["frames", "hinted"] = "frames"
    """prior: what --prior-decay's share of --frames counts: frames, or hinted steps (where
    a hint was shown, so that a sparse source keeps its head start as many hints; at f=k
    about 1/k of the frames are hinted, a little more with short episodes, so a decay above
    1/k may never end, and the run warns of it). The committed prior runs with a decay
    (configs/hint_use_*.yaml, student_llm_pickup.yaml) counted hinted steps; a run saved
    before this setting did."""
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
    tenth of --frames, at least 10,000 frames apart (a point costs about as much as 1,000
    frames of training; a run shorter than that is measured at its end only, and pays more
    than 15% under about 8,000 frames); 0: none. ppo, a2c and dqn (MaskablePPO too). At the
    defaults it cost 10% of a 100,000-frame PickupLoc baseline's wall time on a 2-core
    machine, and about 14% of an oracle-hinted run's (its hinted view, which runs the bot at
    every step, at every second point); less for longer runs, since its cost is per point."""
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
    save_states: int = 0
    """Keep a sample of this many visited states in the run's folder (states.jsonl, one
    JSON line each: the wire request a hint would be asked with, the oracle's action there,
    the frame), a reservoir per third of --frames, to score hint sources on the learner's
    own states (hint-eval --states). The states are those of the episodes in which the
    oracle runs (every one for oracle hints, else --hint-quality-sample's share, drawn at
    each reset): a baseline runs it in those only, for this. Training is the same with or
    without it. 0: none."""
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
    min_confidence: float | None = None
    """--hints llm: a hint whose confidence (the scoring backend's probability of its
    answer) is below this is neutral, reason unsure, counted in summary.json's
    hint_unavailable; one without a confidence (a generative backend's) is neutral too. Sent
    with every call (X-Min-Confidence), to the local server or one named by --server, so
    that methods of one sweep may differ in it and still share a server and its cache (the
    gate reads the cached answer). Unset: the server's own --min-confidence (0 by default:
    every hint). hint-eval --states chooses it (docs/hint-eval.md)."""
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
    """Continue the run in its folder from its newest checkpoint (the episodes after it are
    dropped from episodes.csv and played again); a run that finished with these settings
    is left as it is; without a checkpoint it starts afresh. The same settings are all but
    those that change only how a run is run or reported (progress, plot, json, out, server,
    threads, deadline, ...: rl_trainer.running.checkpoints.RESUME_NEUTRAL): a summary or a
    checkpoint of other settings is refused, naming them, and nothing is touched. Without
    --resume an earlier run's checkpoints go to checkpoints.stale/. A checkpoint unpickles
    (SB3's zip and buffers do): resume only runs of your own. SB3's TensorBoard events
    logged after the checkpoint stay in its log (ours drop them)."""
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
