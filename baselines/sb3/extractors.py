"""The paper's conv network as an SB3 features extractor.

With ``net_arch=[]`` SB3's ``QNetwork`` adds exactly one linear layer (256 -> |A|) after
the extractor, so the SB3 Q-network is the paper's (conv 16, conv 32, dense 256, linear
|A|; :class:`baselines.dqn.networks.PaperQNetwork`) for every Catch size and Pac-Boy::

    from stable_baselines3 import DQN

    policy_kwargs = {"features_extractor_class": PaperConvExtractor, "normalize_images": False, "net_arch": []}
    model = DQN("CnnPolicy", env, policy_kwargs=policy_kwargs)

``normalize_images=False`` because the observations are binary ``uint8`` in 0..1: SB3
would otherwise divide them by 255. The filters follow the observation's size
(:func:`baselines.dqn.networks.conv_spec_for`).
"""

from __future__ import annotations

import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from baselines.dqn.networks import PaperConvTrunk

#: ``policy_kwargs`` that make SB3's DQN ``CnnPolicy`` the paper's network.
PAPER_POLICY_KWARGS: dict = {"normalize_images": False, "net_arch": []}


class PaperConvExtractor(BaseFeaturesExtractor):
    """conv 16 -> conv 32 -> dense 256 (ReLU each) on a ``(C, H, W)`` image.

    Args:
        observation_space: a ``Box`` of shape ``(C, H, W)`` (Catch ``(1, N, N)``, Pac-Boy
            ``(4, 11, 11)``).
        features_dim: width of the dense layer (256 in the paper).
    """

    def __init__(self, observation_space: spaces.Box, features_dim: int = 256) -> None:
        if len(observation_space.shape) != 3:
            raise ValueError(f"expected a (C, H, W) observation space, got shape {observation_space.shape}")
        super().__init__(observation_space, features_dim)
        self.trunk = PaperConvTrunk(tuple(observation_space.shape), features=features_dim)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        """``float32[B, C, H, W]`` -> ``float32[B, features_dim]``."""
        return self.trunk(observations)


def paper_policy_kwargs(**extra: object) -> dict:
    """``policy_kwargs`` for SB3's ``CnnPolicy``: the paper's network, plus ``extra`` (e.g. the optimiser)."""
    return {"features_extractor_class": PaperConvExtractor, **PAPER_POLICY_KWARGS, **extra}
