"""The SB3 callbacks of a run: the episode log with TensorBoard's hint figures, the run's
checkpoints, the hint schedule's progress and the prior's head start."""

from __future__ import annotations

from typing import Any, Literal

from stable_baselines3.common.callbacks import BaseCallback

from rl_trainer.core.schedule import HintSchedule
from rl_trainer.running.checkpoints import RunCheckpoints
from rl_trainer.running.runlog import EpisodeLog


class EpisodeLogCallback(BaseCallback):
    """Records every finished episode; logs the shares of hinted and followed steps."""

    def __init__(self, episodes: EpisodeLog) -> None:
        super().__init__()
        self.episodes = episodes

    def _on_step(self) -> bool:
        before = len(self.episodes.episodes)
        self.episodes.on_step(self.num_timesteps, self.locals["infos"])
        for episode in self.episodes.episodes[before:]:
            self.logger.record_mean("episode/success", float(episode.success))
            if episode.hint_available is not None:
                self.logger.record_mean("hints/available", episode.hint_available)
            if episode.hint_followed is not None:
                self.logger.record_mean("hints/followed", episode.hint_followed)
        return True


class CheckpointRunCallback(BaseCallback):
    """Takes the run's checkpoints (when due) at the start of each rollout: the update of
    the previous one is done then, so the model has learnt from every frame counted, and
    neither PPO's rollout buffer nor a transition in flight needs keeping (an off-policy
    model's replay buffer is saved whole)."""

    def __init__(self, checkpoints: RunCheckpoints) -> None:
        super().__init__()
        self.checkpoints = checkpoints

    def _on_rollout_start(self) -> None:
        self.checkpoints.at_boundary(self.model)

    def _on_step(self) -> bool:
        return True


class HintProgress(BaseCallback):
    """Tells the hint schedule the share of the budget done, at every step, so that a
    withdrawal (``--hint-withdraw``) follows the frames: counted from the model's own
    frames, a resumed run goes on where it was."""

    def __init__(self, schedule: HintSchedule, frames: int) -> None:
        super().__init__()
        self.schedule = schedule
        self.frames = max(frames, 1)

    def _on_step(self) -> bool:
        self.schedule.progress = self.num_timesteps / self.frames
        return True


class PriorHeadStart(BaseCallback):
    """Lets the prior's head start ``g0`` fall linearly to 0 over ``over`` frames
    (``--prior-decay``, a share of ``--frames`` as ``--kickstart-decay`` is), or over ``over``
    hinted steps (``--prior-decay-unit hinted``: the steps where a hint was shown), setting it
    at each rollout's start (so that a rollout and its update see one policy). A source must earn
    its trust (the learnt ``speed·w``) before the head start is gone, or the policy is left
    to read the hint as an observation only.

    Why: a bad source's trust is unlearnt only from returns, and following a wrong hint half
    the time keeps them near 0 (GoToObj, always-wrong hints: 5% success after 5,000 frames
    against the baseline's 20%, the hint still followed 48% of the time; docs/hint-use.md),
    while a good source's returns come at once (the oracle on PickupLoc: 50% success after
    1,700 frames). Counted in hinted steps, the evidence about a source comes only where it
    was shown, so a hint every fifth step keeps its head start five times as many frames
    (the oracle at f=5 on PickupLoc, seed 0, d = 0.1: 50% success after 40,280 frames
    counted in frames, 11,832 counted in hinted steps, 10,968 without the decay); but then a
    share of --frames is not a share of the run (at f=5 a decay above 0.2 never ends), so
    frames are the default unit and hinted steps the setting's other value.

    Not on every level do a good source's returns come at once: on UnlockPickup, where a win
    needs most of about 20 steps followed, a decay of 0.1 lost the oracle after 4,504 frames
    (the kept head start learnt the level), so ``--prior-decay`` is 0, and this callback
    absent, unless asked for.
    """

    def __init__(self, over: float, unit: Literal["frames", "hinted"] = "frames") -> None:
        super().__init__()
        if over <= 0:
            raise ValueError(f"the head start falls over a positive number of steps, not {over}")
        self.over, self.unit = over, unit
        self._shown = 0

    def _head(self) -> Any:
        return self.model.policy.action_net  # the prior's PriorHead

    def _on_rollout_start(self) -> None:
        head = self._head()
        # A resumed model's num_timesteps and the head's buffer both come back from the
        # checkpoint, so the fall goes on where it was in either unit.
        gone = self.num_timesteps if self.unit == "frames" else head.hinted_steps.item()
        head.head_start.fill_(max(0.0, 1.0 - gone / self.over))

    def _on_step(self) -> bool:
        # Counted in Python on the per-step path; the buffer is written once per rollout.
        self._shown += sum(
            bool((i.get("hint") or {}).get("available")) for i in self.locals["infos"]
        )
        return True

    def _on_rollout_end(self) -> None:
        self._head().hinted_steps += self._shown
        self._shown = 0
