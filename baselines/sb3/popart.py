"""Pop-Art DQN ("DQN-scaled" in the paper): SB3's DQN with adaptively normalised targets.

van Hasselt, Guez, Hessel, Mnih, Silver, *Learning values across many orders of
magnitude* (NeurIPS 2016, arXiv 1602.07714). Both Q-networks output *normalised* values
``q~``; the unnormalised values are ``Q = sigma * q~ + mu``. On every gradient step:

1. the TD targets are built from the unnormalised target network:
   ``y = r + (1 - d) * gamma * max_a (sigma * q~_target(s', a) + mu)``;
2. **ART**: exponential moving averages of the first and second moments of ``y``,
   ``mu <- (1 - beta) mu + beta mean(y)``, ``nu <- (1 - beta) nu + beta mean(y^2)``,
   ``sigma = sqrt(max(nu - mu^2, sigma_min^2))`` (the batch mean is one EMA step per
   minibatch, as in rlax's ``art``; the Pop-Art paper updates per sample);
3. **POP**: the last linear layer of *both* the online and the target network is
   rescaled so that their unnormalised outputs are unchanged,
   ``W' = W sigma_old / sigma_new``, ``b' = (sigma_old b + mu_old - mu_new) / sigma_new``;
4. the Huber loss (as SB3's DQN) between ``q~(s, a)`` and the normalised target
   ``(y - mu) / sigma``.

The statistics ``popart_mu``, ``popart_nu``, ``popart_sigma`` (0-d float32 tensors) are
registered buffers of the policy, so they are in its ``state_dict`` with the weights (SB3's
``save`` / ``load``, and the learner's checkpoints) and follow the policy's device. They
start at ``mu = 0, nu = 1, sigma = 1`` (the identity). Greedy actions need no change
(argmax is invariant to ``sigma > 0`` affine maps); :meth:`PopArtDQN.q_values` gives the
unnormalised values.

``sigma_min`` (default ``1e-4``) keeps ``sigma`` away from 0 when the targets are
(nearly) constant, e.g. before any reward has been seen: without it the normalised
targets and the POP factor ``sigma_old / sigma_new`` would blow up. It also absorbs
``nu - mu^2 < 0`` from rounding. The optimiser state (RMSprop's averages) is not
rescaled by POP, as in the paper.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from stable_baselines3 import DQN
from stable_baselines3.common.policies import BasePolicy
from torch import nn
from torch.nn import functional as F


def output_layer(q_net: nn.Module) -> nn.Linear:
    """The last ``nn.Linear`` of an SB3 ``QNetwork`` (the layer that POP rescales)."""
    linears = [module for module in q_net.q_net.modules() if isinstance(module, nn.Linear)]
    if not linears:
        raise ValueError("the Q-network has no linear output layer")
    return linears[-1]


class PopArtDQN(DQN):
    """DQN with Pop-Art target normalisation (see the module docs).

    Args:
        policy, env: as :class:`stable_baselines3.DQN`.
        popart_beta: step size of the moment EMAs (the paper's 0.00025).
        popart_sigma_min: lower bound on sigma.
        **kwargs: every other :class:`stable_baselines3.DQN` argument.
    """

    def __init__(
        self,
        policy: str | type[BasePolicy],
        env: Any,
        popart_beta: float = 0.00025,
        popart_sigma_min: float = 1e-4,
        **kwargs: Any,
    ) -> None:
        if not 0.0 < popart_beta <= 1.0:
            raise ValueError(f"popart_beta must be in (0, 1], got {popart_beta}")
        if not popart_sigma_min > 0.0:
            raise ValueError(f"popart_sigma_min must be > 0, got {popart_sigma_min}")
        # set before DQN.__init__, which calls _setup_model
        self.popart_beta = float(popart_beta)
        self.popart_sigma_min = float(popart_sigma_min)
        super().__init__(policy, env, **kwargs)

    def _setup_model(self) -> None:
        super()._setup_model()
        for name, value in (("popart_mu", 0.0), ("popart_nu", 1.0), ("popart_sigma", 1.0)):
            self.policy.register_buffer(name, th.tensor(value, dtype=th.float32, device=self.device))

    @property
    def popart_stats(self) -> tuple[float, float, float]:
        """``(mu, nu, sigma)`` as Python floats."""
        policy = self.policy
        return float(policy.popart_mu), float(policy.popart_nu), float(policy.popart_sigma)

    def q_values(self, observations: th.Tensor, target: bool = False) -> th.Tensor:
        """Unnormalised Q-values ``float32[B, |A|]`` of the online (or target) network."""
        net = self.q_net_target if target else self.q_net
        return self.policy.popart_sigma * net(observations) + self.policy.popart_mu

    @th.no_grad()
    def update_statistics(self, targets: th.Tensor) -> None:
        """ART on the unnormalised ``targets`` (any shape, e.g. ``[B, 1]``), then POP on both networks."""
        policy = self.policy
        mu_old, sigma_old = policy.popart_mu.clone(), policy.popart_sigma.clone()
        beta = self.popart_beta
        targets = targets.detach().float()
        policy.popart_mu.mul_(1.0 - beta).add_(beta * targets.mean())
        policy.popart_nu.mul_(1.0 - beta).add_(beta * targets.square().mean())
        variance = (policy.popart_nu - policy.popart_mu.square()).clamp(min=self.popart_sigma_min**2)
        policy.popart_sigma.copy_(variance.sqrt())
        mu_new, sigma_new = policy.popart_mu, policy.popart_sigma
        for net in (self.q_net, self.q_net_target):
            layer = output_layer(net)
            layer.weight.mul_(sigma_old / sigma_new)
            layer.bias.mul_(sigma_old).add_(mu_old - mu_new).div_(sigma_new)

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        """DQN's update on Pop-Art-normalised targets (steps 1-4 of the module docs)."""
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)

        losses = []
        for _ in range(gradient_steps):
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma

            with th.no_grad():
                next_q_values = self.q_values(replay_data.next_observations, target=True).max(dim=1).values
                targets = replay_data.rewards + (1 - replay_data.dones) * discounts * next_q_values.reshape(-1, 1)
                self.update_statistics(targets)
                normalised_targets = (targets - self.policy.popart_mu) / self.policy.popart_sigma

            current_q_values = th.gather(self.q_net(replay_data.observations), dim=1, index=replay_data.actions.long())
            loss = F.smooth_l1_loss(current_q_values, normalised_targets)
            losses.append(loss.item())

            self.policy.optimizer.zero_grad()
            loss.backward()
            th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
            self.policy.optimizer.step()

        self._n_updates += gradient_steps
        mu, _, sigma = self.popart_stats
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/loss", np.mean(losses))
        self.logger.record("train/popart_mu", mu)
        self.logger.record("train/popart_sigma", sigma)
