"""``torch.optim.RMSprop`` with the same bits and a square root that does not stall on zeros.

torch 2.13's CPU ``sqrt`` (and ``_foreach_sqrt``) takes a slow path for zero and denormal
inputs: on the 2-core AMD EPYC VM a ``[256, 2592]`` float32 tensor (Catch 84's dense layer)
takes 0.33 ms when its values are normal, 2.1 ms when they are all zero and 3.2 ms when half
of them are (``docs/speed.md``, "The update, profiled"). RMSprop's square averages are full
of such values: a dead ReLU unit's weights get zero gradients for good, and their square
averages decay by ``alpha`` per step through the denormals to zero.

:class:`RMSprop` runs torch's ``foreach`` step op for op, with one addition that changes no
bit of the result: the square averages are clamped below at :func:`sqrt_floor` before the
square root. For any square average ``v`` under that floor, ``sqrt(v) + eps`` rounds to
``eps`` in float32, whether ``v`` was clamped or not, so the parameters, the square
averages and the optimizer's state come out bit for bit as torch's (tested against both of
torch's implementations, ``tests/test_rmsprop.py``). Only the temporary ``sqrt(v) + eps``
differs, and it never leaves the step.

The state and the ``state_dict`` are torch's own (a checkpoint of one loads into the other).
Settings the fast step does not cover (centered, weight decay, ``maximize``, complex or
non-CPU parameters, ``differentiable``, ``capturable``) go to torch's step unchanged.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from torch.optim.rmsprop import rmsprop as torch_rmsprop


def sqrt_floor(eps: float) -> float:
    """The square average below which ``sqrt(v) + eps`` is ``eps`` in float32, with room to spare.

    ``(spacing(eps) / 4) ** 2``: the square root of anything below it is under a quarter of
    the gap between ``eps`` and the next float32, so adding it to ``eps`` rounds back to
    ``eps`` even through a square root a few ulps off. 0 for ``eps = 0`` (no clamp).
    """
    if eps <= 0:
        return 0.0
    return (float(np.spacing(np.float32(eps))) / 4) ** 2


class RMSprop(torch.optim.RMSprop):
    """``torch.optim.RMSprop`` (same arguments, state and results) with a faster step on the CPU.

    Args:
        params, lr, alpha, eps, weight_decay, momentum, centered, capturable, foreach,
        maximize, differentiable: as for ``torch.optim.RMSprop``.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._scratch: dict[int, list[torch.Tensor]] = {}

    @torch.no_grad()
    def step(self, closure: Callable[[], float] | None = None) -> float | None:
        """One optimisation step (see the module docs); ``closure`` as for ``torch.optim``."""
        if not hasattr(self, "_init_group"):  # a torch without it: its own step, unchanged
            return super().step(closure)
        loss = None
        if closure is not None:
            with torch.enable_grad():
                loss = closure()
        for group_index, group in enumerate(self.param_groups):
            params: list[torch.Tensor] = []
            grads: list[torch.Tensor] = []
            square_avgs: list[torch.Tensor] = []
            grad_avgs: list[torch.Tensor] = []
            momentum_buffers: list[torch.Tensor] = []
            steps: list[torch.Tensor] = []
            has_complex = self._init_group(group, params, grads, square_avgs, momentum_buffers, grad_avgs, steps)
            if not params:
                continue
            if plain_cpu_group(group, params, has_complex):
                scratch = self._scratch_for(group_index, square_avgs)
                _clamped_step(params, grads, square_avgs, momentum_buffers, steps, group, scratch)
                continue
            torch_rmsprop(
                params, grads, square_avgs, grad_avgs, momentum_buffers, steps,
                lr=group["lr"], alpha=group["alpha"], eps=group["eps"], weight_decay=group["weight_decay"],
                momentum=group["momentum"], centered=group["centered"], foreach=group["foreach"],
                maximize=group["maximize"], differentiable=group["differentiable"],
                capturable=group["capturable"], has_complex=has_complex,
            )  # fmt: skip
        return loss

    def _scratch_for(self, group_index: int, square_avgs: list[torch.Tensor]) -> list[torch.Tensor]:
        """Buffers like ``square_avgs`` for the step's ``sqrt(v) + eps``, kept between steps (not in the state).

        A fresh tensor per step costs more than its arithmetic: Catch 84's dense layer is
        2.6 MB, which the allocator maps anew each time. Measured in an update profile: the
        clamp into a fresh tensor 1.7 ms, against 0.1 ms into a kept one; the update's page
        faults went from about 146 to 0.
        """
        scratch = self._scratch.get(group_index)
        matches = scratch is not None and len(scratch) == len(square_avgs)
        if matches:
            matches = all(
                b.shape == v.shape and b.dtype == v.dtype and b.stride() == v.stride()
                for b, v in zip(scratch, square_avgs, strict=True)
            )
        if not matches:
            scratch = self._scratch[group_index] = [torch.empty_like(v) for v in square_avgs]
        return scratch


def plain_cpu_group(group: dict, params: list[torch.Tensor], has_complex: bool = False) -> bool:
    """Whether an RMSprop parameter group is plain, over CPU parameters of one dtype.

    Plain: no centering, weight decay, ``maximize``, complex parameters, ``differentiable``,
    ``capturable`` or tensor ``lr``: the groups :func:`_clamped_step` (and
    :mod:`baselines.dqn.numpy_update`) compute as torch's step would.
    """
    plain = not (group["centered"] or group["weight_decay"] or group["maximize"] or has_complex)
    unusual = group["differentiable"] or group["capturable"] or isinstance(group["lr"], torch.Tensor)
    same_kind = all(p.device.type == "cpu" and p.dtype == params[0].dtype for p in params)
    return plain and not unusual and same_kind


def _clamped_step(
    params: list[torch.Tensor],
    grads: list[torch.Tensor],
    square_avgs: list[torch.Tensor],
    momentum_buffers: list[torch.Tensor],
    steps: list[torch.Tensor],
    group: dict,
    scratch: list[torch.Tensor],
) -> None:
    """Torch's ``_multi_tensor_rmsprop`` step for one plain CPU group, the square root of clamped averages."""
    lr, alpha, eps, momentum = float(group["lr"]), group["alpha"], group["eps"], group["momentum"]
    torch._foreach_add_(steps, torch.tensor(1.0), alpha=1.0)
    torch._foreach_mul_(square_avgs, alpha)
    torch._foreach_addcmul_(square_avgs, grads, grads, value=1 - alpha)
    avg, floor = scratch, sqrt_floor(eps)  # the state stays unclamped
    for out, square_avg in zip(avg, square_avgs, strict=True):  # one pass each (a foreach copy + clamp: two)
        torch.clamp_min(square_avg, floor, out=out)
    torch._foreach_sqrt_(avg)
    torch._foreach_add_(avg, eps)
    if momentum > 0:
        torch._foreach_mul_(momentum_buffers, momentum)
        torch._foreach_addcdiv_(momentum_buffers, grads, avg)
        torch._foreach_add_(params, momentum_buffers, alpha=-lr)
    else:
        torch._foreach_addcdiv_(params, grads, avg, value=-lr)
