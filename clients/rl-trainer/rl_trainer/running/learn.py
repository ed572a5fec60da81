"""A model's training loop up to its budget: SB3's ``learn`` with the run's callbacks, or
our REINFORCE's and masked DQN's own loop with the same episode log, checkpoints, progress
and self-play refresh."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from rl_trainer.core.schedule import HintSchedule
from rl_trainer.running import checkpoints
from rl_trainer.running.runlog import EpisodeLog
from rl_trainer.running.settings import opponent_of
from rl_trainer.train import TrainArgs

logger = logging.getLogger(__name__)


def learn(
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

        if args.prior_decay_unit == "hinted" and args.prior_decay * args.hint_every > 1:
            logger.warning(
                "--prior-decay %g counted in hinted steps may never end at --hint-every %d "
                "(about 1/%d of --frames are hinted): part of the head start may stay",
                args.prior_decay,
                args.hint_every,
                args.hint_every,
            )
        callbacks.append(PriorHeadStart(args.prior_decay * args.frames, args.prior_decay_unit))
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
