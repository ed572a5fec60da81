"""The SB3 callback that feeds the episode log and TensorBoard's hint figures."""

from __future__ import annotations

from stable_baselines3.common.callbacks import BaseCallback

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
