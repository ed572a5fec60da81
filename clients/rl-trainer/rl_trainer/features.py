"""The policy's feature extractor for Minigrid observations, hints included.

SB3's default for a 7×7×3 image is NatureCNN, which needs images of at least 36×36. This is
the small CNN of the BabyAI/rl-starter-files agents for the image, a GRU over the mission's
word ids when present, and every other key (direction, hint, hint availability) flattened,
already one-hot where it is discrete (SB3's ``preprocess_obs`` does that).
"""

from __future__ import annotations

import torch
from gymnasium import spaces
from stable_baselines3.common.preprocessing import get_flattened_obs_dim
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

WORD_VOCAB = 256
WORD_DIM = 32
MISSION_DIM = 64


class MinigridFeatures(BaseFeaturesExtractor):
    def __init__(self, observation_space: spaces.Dict) -> None:
        image = observation_space["image"]
        assert image.shape is not None
        # SB3 moves an image's channels first (VecTransposeImage); REINFORCE does not.
        self.channels_first = image.shape[0] in (1, 3, 4) and image.shape[-1] not in (1, 3, 4)
        if self.channels_first:
            channels, width, height = image.shape
        else:
            width, height, channels = image.shape
        cnn = nn.Sequential(
            nn.Conv2d(channels, 16, 2),
            nn.ReLU(),
            nn.MaxPool2d(2),
            nn.Conv2d(16, 32, 2),
            nn.ReLU(),
            nn.Conv2d(32, 64, 2),
            nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            cnn_dim = int(cnn(torch.zeros(1, channels, width, height)).shape[1])
        others = [k for k in observation_space.spaces if k not in ("image", "mission")]
        other_dim = sum(get_flattened_obs_dim(observation_space[k]) for k in others)
        has_mission = "mission" in observation_space.spaces
        super().__init__(
            observation_space, cnn_dim + other_dim + (MISSION_DIM if has_mission else 0)
        )
        self.cnn = cnn
        self.others = others
        if has_mission:
            self.words = nn.Embedding(WORD_VOCAB, WORD_DIM, padding_idx=0)
            self.gru = nn.GRU(WORD_DIM, MISSION_DIM, batch_first=True)
        self.has_mission = has_mission

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        # Minigrid's image holds small indices, not intensities: no /255.
        image = observations["image"].float()
        if not self.channels_first:
            image = image.permute(0, 3, 1, 2)
        parts = [self.cnn(image)]
        parts += [observations[k].float().flatten(1) for k in self.others]
        if self.has_mission:
            _, hidden = self.gru(
                self.words(observations["mission"].long().clamp(0, WORD_VOCAB - 1))
            )
            parts.append(hidden[-1])
        return torch.cat(parts, dim=1)
