"""One DQN update of the Catch low agent's network in numpy, for :class:`~baselines.dqn.agent.DQNAgent` on the CPU.

Why: :class:`~baselines.dqn.networks.LowAgentNetwork` has 46k parameters, so an update of
it (batch 32: the target and online forward passes, the backward pass, RMSprop) is about
5 MFLOP, tens of microseconds of arithmetic; in torch it took 1.15 ms on the 2-core AMD
EPYC VM, almost all of it per-call overhead (dispatch, autograd, ``foreach`` over six
tensors), and it is what made the SoC learner slower per env step than the flat one
(``docs/speed.md``, "The update, profiled"). :func:`numpy_update_function` does the same
update in a few dozen numpy calls.

**The same update.** Vanilla DQN's target ``r + discount * max_a' Q_target(s', a')``, the
Huber loss averaged over the batch, and torch's RMSprop step (``square_avg = alpha *
square_avg + (1 - alpha) g^2``, ``p -= lr g / (sqrt(square_avg) + eps)``; momentum 0, not
centered, no weight decay: other settings get None, and the agent updates through torch).
The summation order of the matrix products is numpy's BLAS's, not torch's, so float bits
differ from the torch update: learning is checked against it in
``docs/results/dqn_numpy_low_update_agreement.md``.

**The state stays torch's.** The update reads and writes the parameters and the
optimizer's ``square_avg`` and ``step`` through numpy views of the torch tensors (and
creates that state in torch's format on the first step), so target syncs, checkpoints,
``load_state_dict`` and numpy acting see every step, and the optimizer can go on in torch.
Parameter gradients (``.grad``) are not written.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np
import torch
from torch import nn

from baselines.common.rmsprop import plain_cpu_group
from baselines.dqn.networks import LowAgentNetwork

Batch = Mapping[str, np.ndarray]
"""A replay minibatch (:meth:`~baselines.dqn.agent.ReplayBuffer.sample`): obs, actions, rewards, discounts, next_obs."""
UpdateFunction = Callable[[Batch], float]
"""One gradient step on a minibatch; returns the loss."""


def numpy_update_function(
    online: nn.Module, target: nn.Module, optimizer: torch.optim.Optimizer, huber_delta: float
) -> UpdateFunction | None:
    """The numpy update of ``online`` (a :class:`LowAgentNetwork`), or None where there is none.

    None unless both networks are :class:`LowAgentNetwork` s of float32 CPU parameters and
    ``optimizer`` is an RMSprop with one plain parameter group over exactly ``online``'s
    parameters (momentum 0, not centered, no weight decay, not ``maximize``, a float ``lr``).
    """
    if type(online) is not LowAgentNetwork or type(target) is not LowAgentNetwork:
        return None
    params = list(online.parameters())
    if any(p.device.type != "cpu" or p.dtype != torch.float32 for p in [*params, *target.parameters()]):
        return None
    if not isinstance(optimizer, torch.optim.RMSprop) or len(optimizer.param_groups) != 1:
        return None
    group = optimizer.param_groups[0]
    same = len(group["params"]) == len(params) and all(a is b for a, b in zip(group["params"], params, strict=True))
    if group["momentum"] or not plain_cpu_group(group, params) or not same:
        return None
    return _LowAgentUpdate(online, target, optimizer, huber_delta)


def _parameters(network: LowAgentNetwork) -> list[torch.Tensor]:
    """(w1, b1, w2, b2, head weight, head bias): the network's parameters, in ``parameters()`` order."""
    first, second = network.body[0], network.body[2]
    return [first.weight, first.bias, second.weight, second.bias, network.head.weight, network.head.bias]


class _LowAgentUpdate:
    """The update of :func:`numpy_update_function` for one agent's online / target pair."""

    def __init__(self, online: LowAgentNetwork, target: LowAgentNetwork, optimizer: torch.optim.RMSprop, delta: float):
        self.optimizer = optimizer
        self.params = _parameters(online)  # the optimizer's order (numpy_update_function checked it)
        self.tensors = self.params + _parameters(target)
        self.box_size = online.box_size
        self.delta = float(delta)
        self._bound: tuple[list[int], list[torch.Tensor], tuple] | None = None

    def _views(self) -> tuple:
        """Numpy views of the online and target parameters, the square averages and the step counters.

        Built once and kept while every tensor behind them is the same: fetching them anew
        each step cost about 0.17 ms of a 0.55 ms update (module lookups, ``Tensor.numpy()``).
        They are rebuilt when a parameter's storage moved (``param.data = ...``) or the
        optimizer's state holds other tensors (``optimizer.load_state_dict`` makes new ones);
        the old views keep their tensors alive, so a new tensor never reuses their address.
        The optimizer's state is created in torch's format if it is new (what torch's RMSprop
        makes at its first step with momentum 0, not centered).
        """
        states = [self.optimizer.state[param] for param in self.params]
        if self._bound is not None:
            pointers, state_tensors, views = self._bound
            same = all(t.data_ptr() == pointer for t, pointer in zip(self.tensors, pointers, strict=True))
            kept = [tensor for state in states for tensor in (state.get("step"), state.get("square_avg"))]
            if same and all(a is b for a, b in zip(kept, state_tensors, strict=True)):
                return views
        for param, state in zip(self.params, states, strict=True):
            if not state:
                state["step"] = torch.zeros((), dtype=torch.get_default_dtype())
                state["square_avg"] = torch.zeros_like(param, memory_format=torch.preserve_format)
        state_tensors = [tensor for state in states for tensor in (state["step"], state["square_avg"])]
        views = (
            tuple(t.detach().numpy() for t in self.params),
            tuple(t.detach().numpy() for t in self.tensors[len(self.params) :]),
            tuple(state["step"].numpy() for state in states),
            tuple(state["square_avg"].numpy() for state in states),
        )
        self._bound = ([t.data_ptr() for t in self.tensors], state_tensors, views)
        return views

    def __call__(self, batch: Batch) -> float:
        """One gradient step on ``batch`` (obs ``[B, box + messages]``, any real dtype); returns the loss."""
        box = self.box_size
        obs = np.asarray(batch["obs"], dtype=np.float32)
        next_obs = np.asarray(batch["next_obs"], dtype=np.float32)
        actions = np.asarray(batch["actions"], dtype=np.int64)
        size = len(actions)
        rows = np.arange(size)

        online_params, target_params, steps, square_avgs = self._views()
        # target: r + discount * max_a' Q_target(s', a')
        t1, tb1, t2, tb2, th, thb = target_params
        hidden = next_obs[:, :box] @ t1.T
        hidden += tb1
        np.maximum(hidden, 0, out=hidden)
        hidden2 = hidden @ t2.T
        hidden2 += tb2
        hidden = np.maximum(hidden2, 0, out=hidden2)
        hidden_size = hidden.shape[1]
        next_q = hidden @ th[:, :hidden_size].T + next_obs[:, box:] @ th[:, hidden_size:].T + thb
        target = batch["rewards"] + batch["discounts"] * next_q.max(axis=1)

        # online forward, keeping what the backward pass needs
        w1, b1, w2, b2, wh, bh = online_params
        pre1 = obs[:, :box] @ w1.T
        pre1 += b1
        hidden1 = np.maximum(pre1, 0)
        pre2 = hidden1 @ w2.T
        pre2 += b2
        hidden2 = np.maximum(pre2, 0)
        head_in = np.concatenate([hidden2, obs[:, box:]], axis=1)
        q = (head_in @ wh.T + bh)[rows, actions]

        # Huber loss, mean over the batch, and its gradient with respect to Q(s, a)
        error = (q - target).astype(np.float32)
        magnitude = np.abs(error)
        delta = np.float32(self.delta)
        loss = np.where(magnitude < delta, 0.5 * error * error, delta * (magnitude - 0.5 * delta)).mean()
        grad_q = np.zeros((size, wh.shape[0]), dtype=np.float32)
        grad_q[rows, actions] = np.clip(error, -delta, delta) / np.float32(size)

        # backward: ReLU passes the gradient where its output is positive (torch's threshold_backward)
        grad_wh, grad_bh = grad_q.T @ head_in, grad_q.sum(axis=0)
        grad_pre2 = grad_q @ wh[:, :hidden_size]
        grad_pre2 *= pre2 > 0
        grad_w2, grad_b2 = grad_pre2.T @ hidden1, grad_pre2.sum(axis=0)
        grad_pre1 = grad_pre2 @ w2
        grad_pre1 *= pre1 > 0
        grad_w1, grad_b1 = grad_pre1.T @ obs[:, :box], grad_pre1.sum(axis=0)

        # RMSprop, in place on the torch tensors' memory
        group = self.optimizer.param_groups[0]
        lr, alpha, eps = np.float32(group["lr"]), np.float32(group["alpha"]), np.float32(group["eps"])
        grads = (grad_w1, grad_b1, grad_w2, grad_b2, grad_wh, grad_bh)
        for step in steps:
            step += 1  # torch's step counter, a 0-d float tensor, in place
        for param, grad, square_avg in zip(online_params, grads, square_avgs, strict=True):
            scratch = grad * grad  # the gradients are this step's own arrays: reused as scratch below
            scratch *= 1 - alpha
            square_avg *= alpha
            square_avg += scratch
            np.sqrt(square_avg, out=scratch)
            scratch += eps
            np.divide(grad, scratch, out=grad)
            grad *= lr
            param -= grad
        return float(loss)
