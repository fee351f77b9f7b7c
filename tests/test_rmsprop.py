"""``baselines.common.rmsprop.RMSprop``: torch's RMSprop bit for bit, on the square averages that make torch slow."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from baselines.common.rmsprop import RMSprop, sqrt_floor
from baselines.dqn.networks import PaperQNetwork

torch.set_num_threads(1)


def _gradients(params: list[torch.Tensor], step: int, rng: torch.Generator) -> list[torch.Tensor]:
    """Gradients with exact zeros (dead units) and magnitudes from 1e-22 to 1 (squares from denormal to normal).

    Each element keeps its magnitude (log-uniform, drawn from the first draws of ``rng``),
    so that some square averages sit near the clamp and stay there; for the first 40 steps
    every magnitude is 1e-21, so that square averages decay into the denormals too.
    """
    grads = []
    for p in params:
        exponent = -22 * torch.rand(p.shape, generator=torch.Generator().manual_seed(p.numel()))
        if step < 40:
            exponent = torch.full(p.shape, -21.0)
        g = torch.randn(p.shape, generator=rng) * 10.0**exponent
        dead = torch.rand(p.shape, generator=rng) < 0.4  # a fresh pattern each step: zeros and non-zeros mix
        grads.append(g.masked_fill_(dead, 0.0))
    return grads


def _run(optimizer_class, foreach: bool | None, momentum: float, steps: int = 150, **kwargs):
    torch.manual_seed(0)
    network = PaperQNetwork((1, 24, 24), 3)
    # and a parameter at zero, where even the smallest step shows in the bits
    params = [*network.parameters(), torch.nn.Parameter(torch.zeros(2000))]
    optimizer = optimizer_class(params, lr=1e-3, alpha=0.95, eps=1e-7, momentum=momentum, foreach=foreach, **kwargs)
    rng = torch.Generator().manual_seed(1)
    denormal_or_zero = False
    for step in range(steps):
        for p, g in zip(params, _gradients(params, step, rng), strict=True):
            p.grad = g
        optimizer.step()
        averages = [optimizer.state[p]["square_avg"] for p in params]
        denormal_or_zero |= any(bool(((a < 1.17e-38) & (a >= 0)).any()) for a in averages)
    return [p.detach().clone() for p in params], optimizer.state_dict(), denormal_or_zero


@pytest.mark.parametrize("momentum", [0.0, 0.9])
@pytest.mark.parametrize("foreach", [True, False])
def test_rmsprop_is_torch_rmsprop_bit_for_bit(foreach, momentum):
    ours, our_state, reached = _run(RMSprop, True, momentum)
    theirs, their_state, _ = _run(torch.optim.RMSprop, foreach, momentum)
    assert reached  # the averages the clamp acts on were there
    for a, b in zip(ours, theirs, strict=True):
        assert a.view(torch.int32).equal(b.view(torch.int32))
    for key, value in their_state["state"].items():
        for name, tensor in value.items():
            assert our_state["state"][key][name].view(torch.int32).equal(tensor.view(torch.int32)), name


@pytest.mark.parametrize("settings", [{"centered": True}, {"weight_decay": 0.01}, {"maximize": True}])
def test_settings_the_fast_step_does_not_cover_run_torch_step(settings):
    ours, _, _ = _run(RMSprop, True, 0.0, steps=20, **settings)
    theirs, _, _ = _run(torch.optim.RMSprop, True, 0.0, steps=20, **settings)
    assert all(a.equal(b) for a, b in zip(ours, theirs, strict=True))


def test_state_dicts_load_into_each_other_and_the_runs_continue_alike():
    torch.manual_seed(0)
    a_params = [torch.nn.Parameter(torch.randn(50, 20)), torch.nn.Parameter(torch.randn(20))]
    b_params = [torch.nn.Parameter(p.detach().clone()) for p in a_params]
    theirs = torch.optim.RMSprop(a_params, lr=1e-2, alpha=0.95, eps=1e-7, foreach=True)
    rng = torch.Generator().manual_seed(2)
    for step in range(30):
        for p, g in zip(a_params, _gradients(a_params, step, rng), strict=True):
            p.grad = g
        theirs.step()
    ours = RMSprop(b_params, lr=1e-2, alpha=0.95, eps=1e-7, foreach=True)
    with torch.no_grad():
        for a, b in zip(a_params, b_params, strict=True):
            b.copy_(a)
    ours.load_state_dict(copy.deepcopy(theirs.state_dict()))  # torch shares the step tensors otherwise
    for step in range(30, 60):
        grads = _gradients(a_params, step, rng)
        for p, q, g in zip(a_params, b_params, grads, strict=True):
            p.grad, q.grad = g.clone(), g.clone()
        theirs.step()
        ours.step()
    assert all(a.equal(b) for a, b in zip(a_params, b_params, strict=True))
    assert float(ours.state_dict()["state"][0]["step"]) == 60


def test_below_the_floor_sqrt_plus_eps_is_eps_in_float32():
    eps = np.float32(1e-7)
    floor = sqrt_floor(float(eps))
    tiny = np.float32(np.finfo(np.float32).smallest_subnormal)
    values = torch.tensor([0.0, float(tiny), 1e-40, 1e-30, floor * 0.999, floor], dtype=torch.float32)
    assert bool((values <= floor).all())
    assert bool(((torch.sqrt(values) + eps) == eps).all())
    # and the floor is not loose: well above it the square root shows in the sum
    assert bool((torch.sqrt(torch.tensor([floor * 64], dtype=torch.float32)) + eps) > eps)
    assert sqrt_floor(0.0) == 0.0
