"""The paper's networks (appendix), in torch, shared by our DQN and the SB3 baselines.

Flat / high-level Q-network: two conv layers (16 and 32 filters), a dense layer of 256, a
linear output of |A|; ReLU everywhere but the output.

**(decided) Padding: the least that lets every pixel reach the output.** The paper does
not give one. Without padding, a 5x5 / 2 conv on 24 pixels has windows over pixels 0..22
only, and the second conv drops more: the unpadded Catch 24 net saw rows and columns
0..20, so the paddle's row (the bottom one) was invisible, and no agent could learn
Catch on it. Each conv therefore gets the smallest symmetric zero padding ``p`` with
``(n + 2p - k) % s <= p`` (``n`` its input side): 1 on conv1 for Catch 24 and 48, none
elsewhere (the 84 and Pac-Boy nets are the unpadded ones).

============  =================  =================  ==================
input         conv1 filter/str   conv2 filter/str   flattened size
============  =================  =================  ==================
Catch 24      5x5 / 2, pad 1     5x5 / 2            32 x 4 x 4 = 512
Catch 48      5x5 / 2, pad 1     5x5 / 2            32 x 10 x 10 = 3200
Catch 84      8x8 / 4            4x4 / 2            32 x 9 x 9 = 2592
Pac-Boy 11    3x3 / 1            3x3 / 1            32 x 7 x 7 = 1568
============  =================  =================  ==================

**(decided)** Other Catch sizes use the 24/48 filters below 64 pixels and the 84 filters
from 64 up. The low-level Catch agent: two dense layers of 128 (ReLU) on the flattened
bounding box, concatenated with the one-hot message, then a linear output of 3.
Observations are binary uint8 and are only cast to float (no scaling). The sizes are read
from :mod:`baselines.dqn.paper_table`.
"""

from __future__ import annotations

import torch
from torch import nn

from baselines.dqn.paper_table import CATCH_CONV_LARGE, CATCH_CONV_SMALL, CONV_FILTERS, DENSE_UNITS, LOW_AGENT_HIDDEN
from baselines.dqn.paper_table import PAC_BOY_CONV as _PAC_BOY_CONV

ConvSpec = tuple[tuple[int, int], tuple[int, int]]
PAC_BOY_CONV: ConvSpec = _PAC_BOY_CONV


def catch_conv_spec(size: int) -> ConvSpec:
    """(filter, stride) of both conv layers for an N x N Catch screen."""
    return CATCH_CONV_SMALL if size < 64 else CATCH_CONV_LARGE


def conv_spec_for(obs_shape: tuple[int, ...]) -> ConvSpec:
    """The paper's conv spec for an observation of shape (C, H, W): Pac-Boy's for 11 x 11."""
    height = obs_shape[-1]
    return PAC_BOY_CONV if height == 11 else catch_conv_spec(height)


def covering_padding(size: int, kernel: int, stride: int) -> int:
    """Smallest symmetric zero padding with which a conv's windows cover all ``size`` input pixels."""
    padding = 0
    while (size + 2 * padding - kernel) % stride > padding:
        padding += 1
    return padding


def conv_output_side(conv: nn.Conv2d, side: int) -> int:
    """Side in pixels of ``conv``'s output for a square ``side`` x ``side`` input (square kernel, stride, padding)."""
    return (side + 2 * conv.padding[0] - conv.kernel_size[0]) // conv.stride[0] + 1


def conv_layers(trunk: PaperConvTrunk) -> list[tuple[nn.Conv2d, int]]:
    """``[(conv, input side in pixels)]`` of the trunk's two convs, in order: their geometry for im2col code."""
    first, second = trunk.convs[0], trunk.convs[2]
    side = trunk.obs_shape[-1]
    return [(first, side), (second, conv_output_side(first, side))]


class PaperConvTrunk(nn.Module):
    """conv 16 -> conv 32 -> dense 256 (ReLU each): features ``float32[B, 256]`` from ``[B, C, H, W]``.

    Args:
        obs_shape: (C, H, W) of one observation.
        spec: the two (filter, stride) pairs (default: :func:`conv_spec_for`).
        features: width of the dense layer.
    """

    def __init__(
        self, obs_shape: tuple[int, int, int], spec: ConvSpec | None = None, features: int = DENSE_UNITS
    ) -> None:
        super().__init__()
        (k1, s1), (k2, s2) = spec if spec is not None else conv_spec_for(obs_shape)
        side = obs_shape[-1]  # square inputs
        p1 = covering_padding(side, k1, s1)
        p2 = covering_padding((side + 2 * p1 - k1) // s1 + 1, k2, s2)
        self.convs = nn.Sequential(
            nn.Conv2d(obs_shape[0], CONV_FILTERS[0], k1, s1, padding=p1),
            nn.ReLU(),
            nn.Conv2d(CONV_FILTERS[0], CONV_FILTERS[1], k2, s2, padding=p2),
            nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            flat = self.convs(torch.zeros(1, *obs_shape)).shape[1]
        self.dense = nn.Sequential(nn.Linear(flat, features), nn.ReLU())
        self.obs_shape = tuple(obs_shape)
        self.flat_size = flat
        self.features = features

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """``[B, C, H, W]`` (any dtype) -> ``float32[B, features]``."""
        return self.dense(self.convs(obs.float()))


class PaperQNetwork(nn.Module):
    """The flat (and high-level) Q-network: :class:`PaperConvTrunk` then a linear output.

    Args:
        obs_shape: (C, H, W).
        num_actions: |A|, the output size.
    """

    def __init__(self, obs_shape: tuple[int, int, int], num_actions: int, spec: ConvSpec | None = None) -> None:
        super().__init__()
        self.trunk = PaperConvTrunk(obs_shape, spec)
        self.head = nn.Linear(self.trunk.features, num_actions)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """``[B, C, H, W]`` -> Q-values ``float32[B, num_actions]``."""
        return self.head(self.trunk(obs))


class LowAgentNetwork(nn.Module):
    """Catch's low-level agent: dense 128-128 on the box, concat the one-hot message, linear 3.

    Args:
        bbox: side of the box (the observation holds ``bbox**2`` box pixels first).
        num_messages: length of the one-hot message that follows (3, or 4 with silent).
        num_actions: flat actions (3).
        hidden: width of the two dense layers.
    """

    def __init__(self, bbox: int, num_messages: int, num_actions: int = 3, hidden: int = LOW_AGENT_HIDDEN) -> None:
        super().__init__()
        self.box_size = bbox * bbox
        self.body = nn.Sequential(nn.Linear(self.box_size, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU())
        self.head = nn.Linear(hidden + num_messages, num_actions)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """``[B, bbox**2 + num_messages]`` -> Q-values ``float32[B, num_actions]``."""
        obs = obs.float()
        hidden = self.body(obs[:, : self.box_size])
        return self.head(torch.cat([hidden, obs[:, self.box_size :]], dim=1))
