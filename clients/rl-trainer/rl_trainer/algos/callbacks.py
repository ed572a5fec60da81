"""The SB3 callbacks of a run: the episode log with TensorBoard's hint figures, and the
run's checkpoints."""

from __future__ import annotations

from stable_baselines3.common.callbacks import BaseCallback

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
