"""S copies of the paper's Q-network in one flat buffer, with a hand-written forward and backward.

Why: on a small CPU a batch-32 DQN update of :class:`~baselines.dqn.networks.PaperQNetwork`
pays for oneDNN's convolution backward on tiny shapes, the autograd graph and eight
per-parameter optimizer kernels (the square root of denormal square averages among
them). Here every conv is an im2col copy (one strided view, copied) and a batched
matmul, the backward pass is written out (no autograd graph), and the weights of all S
networks live in one ``float32[S, P]`` tensor, so

- S seeds' networks run as one batched matmul per layer (the seed axis is the batch
  axis of ``torch.bmm``): acting and updating S seeds is one pass, not S;
- the optimizer (:class:`FlatRMSprop`) is seven whole-buffer ops instead of seven per
  parameter, and the target sync is one ``copy_``.

What it cannot remove is the arithmetic: about 46M multiply-adds per batch-32 update of
the Catch 24 net (forward of online and target, backward without the input gradient),
which grows linearly with S (``docs/speed.md``).

The networks stay ordinary :class:`~baselines.dqn.networks.PaperQNetwork` modules: their
parameters are *views* of row s of the flat buffer (:meth:`StackedQNetwork.bind`), so
``module.state_dict()`` and ``module(obs)`` see exactly the weights being trained.

Layouts (S seeds, B samples, conv layer i with O_i filters of side k_i, L_i output
positions): conv activations are channels-last, ``float32[S, B * L_i, O_i]``, and a conv
is ``patches[S, B*L, C*k*k] @ W^T[S, C*k*k, O]``. conv1 reads its patches in torch's
``(c, ky, kx)`` weight order; conv2 reads them channels-last, ``(ky, kx, c)``, and its
weights are reordered to match at each call (a 12.8k-float copy). The dense layer reads
the flattened ``(c, y, x)`` order of ``nn.Flatten``, as the module does.

**Exactness across S.** Every per-seed quantity is computed by the same kernel on a
slice of the same shape whatever S is (batched matmuls, per-row reductions and
scatters, elementwise ops on seed rows padded to a multiple of :data:`ALIGN` floats so
vectorised loops split every row at the same offsets), so seed s of a stack of S gives
the same bits as a stack of one (tested over 400 training steps). It does *not* give
the bits of ``nn.Conv2d`` (other kernels, other summation orders): forward and gradients
agree with autograd to float32 rounding (tested).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from baselines.common.rmsprop import sqrt_floor
from baselines.dqn.networks import PaperQNetwork

ALIGN = 64
"""Each seed's row of the flat buffer is padded to a multiple of this many floats (see the module docs)."""


@dataclass(frozen=True)
class _Conv:
    """Geometry of one conv layer: input (C, H, W), filters O x k x k, stride, padding, output (Ho, Wo)."""

    channels: int
    height: int
    width: int
    filters: int
    kernel: int
    stride: int
    padding: int

    @property
    def out_height(self) -> int:
        return (self.height + 2 * self.padding - self.kernel) // self.stride + 1

    @property
    def out_width(self) -> int:
        return (self.width + 2 * self.padding - self.kernel) // self.stride + 1

    @property
    def positions(self) -> int:
        """L: output positions per sample."""
        return self.out_height * self.out_width

    @property
    def patch(self) -> int:
        """C * k * k: inputs per output."""
        return self.channels * self.kernel * self.kernel

    def patches(self, x: torch.Tensor, channels_last: bool) -> torch.Tensor:
        """``[N, L, patch]``: the input window of every output position, copied out of one strided view.

        Args:
            x: ``[N, C, H, W]``, or ``[N, H, W, C]`` with ``channels_last``.
            channels_last: False for the observation (patch order ``(c, ky, kx)``, torch's
                weight layout); True for the previous conv's activations (patch order
                ``(ky, kx, c)``, which keeps the copy's inner loop contiguous).

        A strided view and one copy is 2-3x faster here than a gather with an index.
        """
        p, k, st = self.padding, self.kernel, self.stride
        if channels_last:
            x = F.pad(x, (0, 0, p, p, p, p)) if p else x.contiguous()
            n, h, w, c = x.shape
            shape, strides = (n, self.out_height, self.out_width, k, k, c), (h * w * c, st * w * c, st * c, w * c, c, 1)
        else:
            x = F.pad(x, (p, p, p, p)) if p else x.contiguous()
            n, c, h, w = x.shape
            shape, strides = (n, self.out_height, self.out_width, c, k, k), (c * h * w, st * w, st, h * w, w, 1)
        return x.as_strided(shape, strides).reshape(n, self.positions, self.patch)

    def scatter_index(self) -> torch.Tensor:
        """int64[L * k*k*C]: where each entry of a channels-last patch matrix was read in the padded input.

        The padded input of one sample is ``[H + 2p, W + 2p, C]``, flat; the order matches
        :meth:`patches` with ``channels_last`` (output position, then ``(ky, kx, c)``).
        """
        ky, kx, c = np.meshgrid(np.arange(self.kernel), np.arange(self.kernel), np.arange(self.channels), indexing="ij")
        oy, ox = np.meshgrid(np.arange(self.out_height), np.arange(self.out_width), indexing="ij")
        y = oy.reshape(-1, 1) * self.stride + ky.reshape(1, -1)
        x = ox.reshape(-1, 1) * self.stride + kx.reshape(1, -1)
        flat = (y * (self.width + 2 * self.padding) + x) * self.channels + c.reshape(1, -1)
        return torch.from_numpy(flat.reshape(-1).astype(np.int64))


def _conv_of(layer: nn.Conv2d, height: int, width: int) -> _Conv:
    if layer.kernel_size[0] != layer.kernel_size[1] or layer.stride[0] != layer.stride[1]:
        raise ValueError("only square kernels and strides are supported")
    if layer.padding[0] != layer.padding[1] or layer.dilation != (1, 1) or layer.groups != 1:
        raise ValueError("only symmetric padding, no dilation and no groups are supported")
    return _Conv(
        layer.in_channels, height, width, layer.out_channels, layer.kernel_size[0], layer.stride[0], layer.padding[0]
    )


@dataclass
class _Saved:
    """Activations of a forward pass that the backward pass needs (shapes in :meth:`StackedQNetwork.forward`)."""

    cols1: torch.Tensor
    h1: torch.Tensor
    cols2: torch.Tensor
    h2: torch.Tensor
    flat: torch.Tensor
    h3: torch.Tensor
    w2: torch.Tensor
    """conv2's weights, ``[S, O2, k*k*C]`` in the patches' (ky, kx, c) order."""


class StackedQNetwork:
    """S :class:`PaperQNetwork` s with their weights in one flat ``float32[S, P]`` buffer.

    Args:
        modules: the S networks (same architecture); their current weights are copied into
            :attr:`params` and their parameters are rebound to views of it.
        obs_shape: (C, H, W) of one observation.
        device: where the buffer lives.
    """

    def __init__(self, modules: Sequence[PaperQNetwork], obs_shape: tuple[int, ...], device: Any = "cpu") -> None:
        if not modules or not all(isinstance(m, PaperQNetwork) for m in modules):
            raise TypeError("StackedQNetwork needs one or more PaperQNetwork modules")
        if len(obs_shape) != 3:
            raise ValueError(f"obs_shape must be (C, H, W), got {obs_shape}")
        first = modules[0]
        conv1, conv2 = first.trunk.convs[0], first.trunk.convs[2]
        self.conv1 = _conv_of(conv1, obs_shape[1], obs_shape[2])
        self.conv2 = _conv_of(conv2, self.conv1.out_height, self.conv1.out_width)
        self.obs_shape = tuple(int(d) for d in obs_shape)
        self.num_seeds = len(modules)
        self.num_actions = first.head.out_features
        self.features = first.trunk.features
        self.device = torch.device(device)
        self.names = [name for name, _ in first.named_parameters()]
        self.shapes = [tuple(p.shape) for _, p in first.named_parameters()]
        sizes = [int(np.prod(s)) for s in self.shapes]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int).tolist()
        self.row = -(-self.offsets[-1] // ALIGN) * ALIGN
        """P: floats per seed (the parameters, then zero padding)."""
        for m in modules:
            if [tuple(p.shape) for p in m.parameters()] != self.shapes:
                raise ValueError("all modules must have the same architecture")
        self.params = torch.zeros(self.num_seeds, self.row, device=self.device)
        with torch.no_grad():
            for s, m in enumerate(modules):
                for (lo, hi), p in zip(self._spans(), m.parameters(), strict=True):
                    self.params[s, lo:hi] = p.detach().reshape(-1).to(self.device)
        for s, m in enumerate(modules):
            self.bind(m, self.params, s)
        self.index2 = self.conv2.scatter_index().to(self.device)

    # -- the flat buffer -------------------------------------------------------------------
    def _spans(self) -> list[tuple[int, int]]:
        return list(zip(self.offsets[:-1], self.offsets[1:], strict=True))

    def views(self, flat: torch.Tensor) -> list[torch.Tensor]:
        """The eight layer tensors of ``flat`` (``[S, P]``) as ``[S, *shape]`` views, in parameter order.

        Conv weights come as ``[S, O, C*k*k]`` (the matmul's view of ``(O, C, k, k)``).
        """
        out = []
        for (lo, hi), shape in zip(self._spans(), self.shapes, strict=True):
            rows = flat[:, lo:hi]
            out.append(rows.view(flat.shape[0], shape[0], -1) if len(shape) > 1 else rows)
        return out

    def bind(self, module: PaperQNetwork, flat: torch.Tensor, seed: int) -> None:
        """Make ``module``'s parameters views of row ``seed`` of ``flat`` (shared storage)."""
        named = dict(module.named_modules())
        for name, shape, (lo, hi) in zip(self.names, self.shapes, self._spans(), strict=True):
            owner, _, leaf = name.rpartition(".")
            view = flat[seed, lo:hi].view(shape)
            named[owner]._parameters[leaf] = nn.Parameter(view, requires_grad=False)

    # -- forward ---------------------------------------------------------------------------
    def _channels_last(self, w2: torch.Tensor) -> torch.Tensor:
        """conv2's ``[S, O, C*k*k]`` weights reordered to the channels-last patches' ``(ky, kx, c)`` (a small copy)."""
        c2 = self.conv2
        s, k = w2.shape[0], c2.kernel
        return w2.view(s, c2.filters, c2.channels, k, k).permute(0, 1, 3, 4, 2).reshape(s, c2.filters, -1)

    def forward(self, views: list[torch.Tensor], obs: torch.Tensor, keep: bool = False) -> Any:
        """Q-values ``float32[S, B, A]`` of ``obs`` (``[S, B, C, H, W]``, any dtype) under ``views``.

        With ``keep``, returns ``(q, saved activations)`` for :meth:`loss_and_grad`.
        """
        w1, b1, w2, b2, w3, b3, w4, b4 = views
        c1, c2 = self.conv1, self.conv2
        s, b = obs.shape[0], obs.shape[1]
        cols1 = c1.patches(obs.reshape(s * b, *self.obs_shape), False).view(s, b * c1.positions, c1.patch).float()
        h1 = torch.baddbmm(b1[:, None], cols1, w1.transpose(1, 2)).relu_()  # [S, B*L1, O1], channels-last
        cols2 = c2.patches(h1.view(s * b, c1.out_height, c1.out_width, c1.filters), True)
        cols2 = cols2.view(s, b * c2.positions, c2.patch)
        w2 = self._channels_last(w2)
        h2 = torch.baddbmm(b2[:, None], cols2, w2.transpose(1, 2)).relu_()  # [S, B*L2, O2]
        # nn.Flatten reads (c, y, x): channels first
        flat = h2.view(s, b, c2.positions, c2.filters).transpose(2, 3).reshape(s, b, -1)
        h3 = torch.baddbmm(b3[:, None], flat, w3.transpose(1, 2)).relu_()  # [S, B, F]
        q = torch.baddbmm(b4[:, None], h3, w4.transpose(1, 2))  # [S, B, A]
        if keep:
            return q, _Saved(cols1, h1, cols2, h2, flat, h3, w2)
        return q

    # -- loss and gradient -----------------------------------------------------------------
    def loss_and_grad(
        self,
        views: list[torch.Tensor],
        obs: torch.Tensor,
        actions: torch.Tensor,
        target: torch.Tensor,
        delta: float,
        grad: torch.Tensor,
    ) -> torch.Tensor:
        """Per-seed Huber loss of ``Q(obs, actions)`` against ``target``; its gradient goes into ``grad``.

        Args:
            views: the online parameters (:meth:`views`).
            obs: ``[S, B, C, H, W]``.
            actions: ``int64[S, B]``.
            target: ``float32[S, B]`` (no gradient flows into it).
            delta: the Huber threshold.
            grad: ``float32[S, P]``, overwritten with d(mean loss of seed s)/d(params of seed s).

        Returns:
            ``float32[S]``: the mean loss of each seed's minibatch.
        """
        w1, _, w2, _, w3, _, w4, _ = views
        g1w, g1b, g2w, g2b, g3w, g3b, g4w, g4b = self.views(grad)
        c1, c2 = self.conv1, self.conv2
        s, b = obs.shape[0], obs.shape[1]
        q, saved = self.forward(views, obs, keep=True)
        chosen = q.gather(2, actions[:, :, None]).squeeze(2)
        diff = chosen - target
        absolute = diff.abs()
        quadratic = absolute.clamp(max=delta)
        loss = (0.5 * quadratic * quadratic + delta * (absolute - quadratic)).mean(dim=1)
        # d huber / d diff = clamp(diff, -delta, delta); the mean divides by B
        dchosen = diff.clamp(-delta, delta).div_(b)
        dq = torch.zeros_like(q).scatter_(2, actions[:, :, None], dchosen[:, :, None])
        torch.bmm(dq.transpose(1, 2), saved.h3, out=g4w)
        torch.sum(dq, dim=1, out=g4b)
        dh3 = torch.bmm(dq, w4).mul_(saved.h3 > 0)
        torch.bmm(dh3.transpose(1, 2), saved.flat, out=g3w)
        torch.sum(dh3, dim=1, out=g3b)
        dflat = torch.bmm(dh3, w3).mul_(saved.flat > 0)
        dh2 = dflat.view(s, b, c2.filters, c2.positions).transpose(2, 3).reshape(s, b * c2.positions, c2.filters)
        g2 = torch.bmm(dh2.transpose(1, 2), saved.cols2)  # (ky, kx, c) order: back to torch's (c, ky, kx)
        k = c2.kernel
        g2 = g2.view(s, c2.filters, k, k, c2.channels).permute(0, 1, 4, 2, 3)
        g2w.view(s, c2.filters, c2.channels, k, k).copy_(g2)
        torch.sum(dh2, dim=1, out=g2b)
        dcols2 = torch.bmm(dh2, saved.w2)  # [S, B*L2, k*k*C]
        # col2im: add every patch entry back onto the input it was read from; scatter_add_ adds in
        # index order row by row (deterministic) and is several times faster here than F.fold
        hp, wp = c2.height + 2 * c2.padding, c2.width + 2 * c2.padding
        dh1 = dcols2.new_zeros(s * b, hp * wp * c2.channels)
        dh1.scatter_add_(1, self.index2.expand(s * b, -1), dcols2.view(s * b, -1))
        if c2.padding:
            dh1 = dh1.view(s * b, hp, wp, -1)[:, c2.padding : hp - c2.padding, c2.padding : wp - c2.padding]
        dh1 = dh1.reshape(s, b * c1.positions, c2.channels).mul_(saved.h1 > 0)
        torch.bmm(dh1.transpose(1, 2), saved.cols1, out=g1w)
        torch.sum(dh1, dim=1, out=g1b)
        return loss


class FlatRMSprop:
    """``torch.optim.RMSprop`` (not centered, no weight decay) on one flat ``[S, P]`` parameter tensor.

    The same ops in the same order as torch's ``foreach`` implementation, so the result is
    bit for bit torch's (tested), with one exception that changes no bit: the square
    average is clamped below at :func:`baselines.common.rmsprop.sqrt_floor` before the
    square root, as :class:`baselines.common.rmsprop.RMSprop` does (torch's CPU ``sqrt`` is
    slow on the zeros and denormals that square averages decay into).

    Args:
        params: ``float32[S, P]``, updated in place.
        lr, alpha, eps, momentum: as for ``torch.optim.RMSprop``.
    """

    def __init__(self, params: torch.Tensor, lr: float, alpha: float, eps: float, momentum: float) -> None:
        self.params = params
        self.lr, self.alpha, self.eps, self.momentum = float(lr), float(alpha), float(eps), float(momentum)
        self.square_avg = torch.zeros_like(params)
        self.momentum_buffer = torch.zeros_like(params) if self.momentum > 0 else None
        self.step_count = 0
        self.floor = sqrt_floor(self.eps)
        """Square averages below this give ``sqrt + eps == eps`` in float32."""

    def step(self, grad: torch.Tensor) -> None:
        """One update of :attr:`params` with ``grad`` (``[S, P]``)."""
        self.step_count += 1
        self.square_avg.mul_(self.alpha).addcmul_(grad, grad, value=1 - self.alpha)
        avg = self.square_avg.clamp_min(self.floor).sqrt_().add_(self.eps)
        if self.momentum_buffer is not None:
            self.momentum_buffer.mul_(self.momentum).addcdiv_(grad, avg)
            self.params.add_(self.momentum_buffer, alpha=-self.lr)
        else:
            self.params.addcdiv_(grad, avg, value=-self.lr)

    def state_dict(self) -> dict[str, Any]:
        """The optimizer state, in ``torch.optim`` 's shape (``{"state": {0: {...}}}``), on the CPU."""
        state: dict[str, Any] = {"step": torch.tensor(float(self.step_count))}
        state["square_avg"] = self.square_avg.cpu().clone()
        if self.momentum_buffer is not None:
            state["momentum_buffer"] = self.momentum_buffer.cpu().clone()
        return {"state": {0: state}, "param_groups": [{"lr": self.lr, "alpha": self.alpha, "eps": self.eps}]}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` returned."""
        inner = state["state"][0]
        self.step_count = int(inner["step"])
        self.square_avg.copy_(inner["square_avg"])
        if self.momentum_buffer is not None:
            self.momentum_buffer.copy_(inner["momentum_buffer"])
