"""The paper's Q-networks evaluated in numpy, for acting on the CPU.

An act is a batch-1 forward pass of a network with half a million multiply-adds; in torch
most of its cost is per-call overhead (module dispatch, oneDNN's primitive set-up): about
0.4-0.6 ms on the 2-core AMD EPYC VM, against about 0.17 ms for a first numpy version
(``docs/speed.md``, "DQN levers"). :func:`numpy_q_function` builds the forward pass of
:class:`~baselines.dqn.networks.PaperQNetwork` and
:class:`~baselines.dqn.networks.LowAgentNetwork` from numpy views of the network's
parameters (``Tensor.numpy()`` shares memory), so the optimizer's in-place steps and
``load_state_dict`` are seen without copying anything.

Convolutions are im2col by one ``np.take`` per layer: the index arrays, built once, pick
every window of a zero-padded channels-last buffer in the weight's own memory order
(``(in_channel, ky, kx)`` for a contiguous weight, ``(ky, kx, in_channel)`` for a
channels-last one), so that a window row times the weight viewed as a matrix is the conv. The
result equals torch's up to float summation order (about 1e-6 relative), so an argmax can
differ on a near-tie: acting through numpy changes float bits, which
``docs/results/dqn_fast_act_agreement.md`` checks against learning with torch's acting.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
from torch import nn

from baselines.dqn.networks import LowAgentNetwork, PaperQNetwork, conv_layers, conv_output_side

QFunction = Callable[[np.ndarray], np.ndarray]
"""``obs[B, ...]`` (any real dtype) -> Q-values ``float32[B, num_actions]``."""


def numpy_q_function(network: nn.Module) -> QFunction | None:
    """A numpy forward pass of ``network``, or None where there is none.

    There is one for a :class:`PaperQNetwork` or :class:`LowAgentNetwork` whose parameters
    are float32 CPU tensors (any other module, or one on another device, gets None: the
    caller acts through torch).
    """
    params = list(network.parameters())
    if not params or any(p.device.type != "cpu" or p.dtype != torch.float32 for p in params):
        return None
    if type(network) is PaperQNetwork:
        try:
            return _ConvQ(network)
        except ValueError:  # weights in a layout the numpy path does not read: torch acts
            return None
    if type(network) is LowAgentNetwork:
        return _LowAgentQ(network)
    return None


def _view(param: torch.Tensor) -> np.ndarray:
    """A numpy view of a parameter's storage (no copy: later in-place updates show through)."""
    return param.detach().numpy()


def _flat_weight(weight: torch.Tensor) -> tuple[np.ndarray, bool]:
    """A conv weight ``[out, in, k, k]`` as a live numpy matrix ``[out, in * k * k]``, and whether it is channels-last.

    Columns run ``(c, ky, kx)`` for a contiguous weight, ``(ky, kx, c)`` for one in
    ``torch.channels_last`` (the learners' layout on the CPU: ``DQNAgent``); either way the
    matrix is a view of the parameter's memory, never a copy that training would leave stale.

    Raises:
        ValueError: a weight in neither layout.
    """
    view = _view(weight)
    if weight.is_contiguous():
        flat, channels_last = view.reshape(len(view), -1), False
    elif weight.is_contiguous(memory_format=torch.channels_last):
        flat, channels_last = view.transpose(0, 2, 3, 1).reshape(len(view), -1), True
    else:
        raise ValueError(f"a conv weight of strides {weight.stride()}: neither contiguous nor channels-last")
    if not np.shares_memory(flat, view):
        raise ValueError(f"a conv weight of strides {weight.stride()} does not flatten without a copy")
    return flat, channels_last


class _ConvLayer:
    """One ``nn.Conv2d`` (square kernel, square input) as a gather and a matrix product, channels last.

    ``input_buffer`` is the zero-padded input ``float32[B, side + 2 pad, side + 2 pad, in]``;
    :meth:`__call__` returns ``float32[B * out_side**2, out]`` (positions row-major, then
    channels), after ReLU.
    """

    def __init__(self, conv: nn.Conv2d, side: int) -> None:
        self.kernel, self.stride, self.pad = conv.kernel_size[0], conv.stride[0], conv.padding[0]
        self.in_channels, self.out_channels = conv.in_channels, conv.out_channels
        self.side = side
        self.padded_side = side + 2 * self.pad
        self.out_side = conv_output_side(conv, side)
        self.weight, channels_last = _flat_weight(conv.weight)  # [out, in * k * k], a view
        self.bias = _view(conv.bias)
        # window index (oy, ox) x weight index (c, ky, kx) -> flat index into [H_pad, W_pad, C]
        oy, ox, c, ky, kx = np.ix_(*(np.arange(n) for n in (self.out_side, self.out_side, self.in_channels,
                                                             self.kernel, self.kernel)))
        flat = ((oy * self.stride + ky) * self.padded_side + (ox * self.stride + kx)) * self.in_channels + c
        if channels_last:  # the weight's columns run (ky, kx, c)
            flat = flat.transpose(0, 1, 3, 4, 2)
        self.windows = flat.reshape(self.out_side * self.out_side, -1).astype(np.intp)
        self._buffers: dict[int, np.ndarray] = {}

    def input_buffer(self, batch: int) -> np.ndarray:
        """The zero-padded input buffer for ``batch`` observations (reused; borders stay zero)."""
        buffer = self._buffers.get(batch)
        if buffer is None:
            shape = (batch, self.padded_side, self.padded_side, self.in_channels)
            buffer = self._buffers[batch] = np.zeros(shape, np.float32)
        return buffer

    def interior(self, buffer: np.ndarray) -> np.ndarray:
        """The part of ``buffer`` the input goes into (inside the padding)."""
        p = self.pad
        return buffer[:, p : p + self.side, p : p + self.side, :]

    def __call__(self, buffer: np.ndarray) -> np.ndarray:
        batch = len(buffer)
        # np.take: about half the time of fancy indexing for these sizes
        columns = np.take(buffer.reshape(batch, -1), self.windows, axis=1)  # [B, positions, in * k * k]
        out = columns.reshape(-1, self.weight.shape[1]) @ self.weight.T
        out += self.bias
        return np.maximum(out, 0, out=out)


class _ConvQ:
    """:class:`PaperQNetwork` in numpy: two conv layers, dense, linear head."""

    def __init__(self, network: PaperQNetwork) -> None:
        trunk = network.trunk
        self.conv1, self.conv2 = (_ConvLayer(conv, side) for conv, side in conv_layers(trunk))
        dense, head = trunk.dense[0], network.head
        self.dense_weight, self.dense_bias = _view(dense.weight), _view(dense.bias)
        self.head_weight, self.head_bias = _view(head.weight), _view(head.bias)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs)
        batch = len(obs)
        first = self.conv1.input_buffer(batch)
        self.conv1.interior(first)[...] = obs.transpose(0, 2, 3, 1)  # [B, C, H, W] -> channels last
        hidden = self.conv1(first)  # [B * side1**2, 16]
        side1, conv2 = self.conv1.out_side, self.conv2
        if conv2.pad:
            second = conv2.input_buffer(batch)
            conv2.interior(second)[...] = hidden.reshape(batch, side1, side1, -1)
        else:
            second = hidden.reshape(batch, side1, side1, -1)
        hidden = conv2(second)  # [B * side2**2, 32]
        # torch flattens [B, 32, side2, side2] channel-major
        flat = hidden.reshape(batch, -1, conv2.out_channels).transpose(0, 2, 1).reshape(batch, -1)
        features = flat @ self.dense_weight.T
        features += self.dense_bias
        np.maximum(features, 0, out=features)
        q = features @ self.head_weight.T
        q += self.head_bias
        return q


class _LowAgentQ:
    """:class:`LowAgentNetwork` in numpy: dense-dense on the box, then the head on [hidden, message]."""

    def __init__(self, network: LowAgentNetwork) -> None:
        first, second = network.body[0], network.body[2]
        self.box_size = network.box_size
        self.w1, self.b1 = _view(first.weight), _view(first.bias)
        self.w2, self.b2 = _view(second.weight), _view(second.bias)
        hidden = self.w2.shape[0]
        head_weight = _view(network.head.weight)
        self.head_hidden, self.head_message = head_weight[:, :hidden], head_weight[:, hidden:]
        self.head_bias = _view(network.head.bias)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        hidden = obs[:, : self.box_size] @ self.w1.T
        hidden += self.b1
        np.maximum(hidden, 0, out=hidden)
        hidden2 = hidden @ self.w2.T
        hidden2 += self.b2
        np.maximum(hidden2, 0, out=hidden2)
        q = hidden2 @ self.head_hidden.T
        q += obs[:, self.box_size :] @ self.head_message.T
        q += self.head_bias
        return q
