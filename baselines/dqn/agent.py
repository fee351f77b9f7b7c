"""Our own DQN (Mnih et al. 2015), in the paper's Catch settings: config, replay buffer, agent.

The building blocks the Catch learners of :mod:`baselines.dqn.catch` share:

- :class:`DQNConfig`: the hyper-parameters (defaults: the paper's Catch column).
- :class:`ReplayBuffer`: numpy arrays of transitions, sampled uniformly with replacement
  by an explicit ``np.random.Generator``.
- :class:`DQNAgent`: an online and a target Q-network, RMSprop, epsilon-greedy
  :meth:`~DQNAgent.act`, and :meth:`~DQNAgent.observe`, which stores a transition and runs
  the update and the target sync when they are due.

A :class:`Transition` carries its own bootstrap ``discount``: ``gamma`` for a flat step,
``gamma**k`` for a k-step SMDP transition (the Catch high agent's decision interval), 0
when the episode terminated. The agent therefore knows nothing of gamma or intervals; the
learner that builds the transitions does.

Every counter of an agent (learning starts, learning frequency, target sync, the epsilon
schedule of its learner) is on the agent's *own* clock, its transitions: env steps for a flat
or a per-step agent, decisions for the SMDP high agent. A learner may instead credit a
transition with several ticks of the clock (``observe(transition, ticks=k)``, e.g. a k-step
SMDP interval counted in env steps); the replay buffer still counts transitions.
"""

from __future__ import annotations

import copy
import numbers
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from baselines.common.exploration import LinearSchedule
from baselines.common.rmsprop import RMSprop
from baselines.dqn.denormals import flushed_denormals
from baselines.dqn.numpy_forward import numpy_q_function
from baselines.dqn.numpy_update import numpy_update_function
from baselines.dqn.paper_table import CATCH, PaperDQNSettings


@dataclass(frozen=True)
class DQNConfig:
    """DQN hyper-parameters; the defaults are the paper's Catch column (SoC agents and flat DQN).

    Each default is read from :data:`baselines.dqn.paper_table.CATCH`, where the paper's value
    and our decisions are documented; :meth:`from_paper` builds another column.
    """

    buffer_size: int = CATCH.buffer_size
    """Replay memory, in transitions."""
    batch_size: int = CATCH.batch_size
    """Minibatch size."""
    train_freq: int = CATCH.train_freq
    """One gradient step every ``train_freq`` transitions observed (the paper's learning frequency)."""
    target_update: int = CATCH.target_update
    """Copy the online network into the target network every ``target_update`` transitions
    observed (counted in steps like SB3's ``target_update_interval``, not in updates)."""
    gamma: float = CATCH.gamma
    """Discount of a flat agent. The SoC learner takes each agent's discount from the env's
    ``metadata["discounts"]`` instead."""
    learning_rate: float = CATCH.learning_rate
    """RMSprop step size."""
    momentum: float = CATCH.momentum
    """torch RMSprop's heavy-ball ``momentum`` (0: the table's 0.95 is the decay ``rms_alpha``; see the paper table)."""
    rms_alpha: float = CATCH.rms_alpha
    """RMSprop decay of the mean squared gradient (**decided**, see the paper table)."""
    rms_eps: float = CATCH.rms_eps
    """RMSprop term added to the root mean square (**decided**, see the paper table)."""
    epsilon_initial: float = CATCH.epsilon_initial
    """Exploration at the first transition."""
    epsilon_final: float = CATCH.epsilon_final
    """Exploration after annealing."""
    epsilon_anneal_steps: int = CATCH.epsilon_anneal_steps
    """Transitions over which epsilon falls linearly."""
    learning_starts: int = CATCH.learning_starts
    """No gradient step before this many transitions are stored (**decided**, see the paper table)."""
    huber_delta: float = 1.0
    """The Huber loss is quadratic within ``huber_delta`` of the target, linear outside
    (DQN's error clipping)."""
    device: str = "cpu"
    """Torch device of the networks and the update ("cpu", "cuda", ...)."""

    def __post_init__(self) -> None:
        for name in ("buffer_size", "batch_size", "train_freq", "target_update"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.learning_starts < 0 or self.epsilon_anneal_steps < 0:
            raise ValueError("learning_starts and epsilon_anneal_steps must be >= 0")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {self.gamma}")

    @classmethod
    def from_paper(cls, column: PaperDQNSettings, **overrides: Any) -> DQNConfig:
        """The config of one column of :mod:`baselines.dqn.paper_table` (e.g. ``PAC_BOY``), with ``overrides``."""
        names = {f.name for f in fields(cls)}
        values = {f.name: getattr(column, f.name) for f in fields(column) if f.name in names}
        return cls(**{**values, **overrides})

    def epsilon_schedule(self) -> LinearSchedule:
        """Training epsilon as a function of the agent's transitions observed."""
        return LinearSchedule(self.epsilon_initial, self.epsilon_final, self.epsilon_anneal_steps)


def as_dqn_config(value: DQNConfig | Mapping[str, Any] | None) -> DQNConfig | None:
    """``value`` as a :class:`DQNConfig` (None stays None).

    A config is returned as is; a mapping of its fields (what JSON experiment kwargs hold)
    builds one, the defaults filling the rest.

    Raises:
        TypeError: ``value`` is another type, or the mapping names a field DQNConfig lacks.
    """
    if value is None or isinstance(value, DQNConfig):
        return value
    if not isinstance(value, Mapping):
        raise TypeError(f"a DQN config must be a DQNConfig or a dict of its fields, got {type(value).__name__}")
    known = {f.name for f in fields(DQNConfig)}
    unknown = sorted(set(value) - known)
    if unknown:
        raise TypeError(f"unknown DQNConfig field(s) {unknown}; known: {sorted(known)}")
    return DQNConfig(**value)


@dataclass
class Transition:
    """One transition of one agent (arrays without a batch axis).

    Attributes:
        obs: the observation the action was chosen on, e.g. ``uint8[1, N, N]``.
        action: the action taken (an int).
        reward: the reward to the next observation; for a k-step transition the
            discounted sum ``sum_i gamma**i r_i``.
        discount: the bootstrap factor: ``gamma**k`` (k = 1 for a plain step), or 0.0 if
            the episode terminated (a truncation keeps ``gamma**k``).
        next_obs: the observation after the transition, same shape and dtype as ``obs``.
    """

    obs: np.ndarray
    action: int
    reward: float
    discount: float
    next_obs: np.ndarray


class ReplayBuffer:
    """A ring buffer of transitions in preallocated numpy arrays.

    Args:
        capacity: the most transitions kept; the oldest is overwritten first.
        obs_shape: shape of one observation.
        obs_dtype: dtype of the observations (uint8 for our binary screens).
    """

    def __init__(self, capacity: int, obs_shape: tuple[int, ...], obs_dtype: Any = np.uint8) -> None:
        self.capacity = int(capacity)
        # np.zeros maps pages lazily: an 84x84 buffer costs memory only as it fills
        self.obs = np.zeros((self.capacity, *obs_shape), dtype=obs_dtype)
        self.next_obs = np.zeros((self.capacity, *obs_shape), dtype=obs_dtype)
        self.actions = np.zeros(self.capacity, dtype=np.int64)
        self.rewards = np.zeros(self.capacity, dtype=np.float32)
        self.discounts = np.zeros(self.capacity, dtype=np.float32)
        self.position = 0
        self.size = 0

    def add(self, transition: Transition) -> None:
        """Store one transition (copies its arrays)."""
        i = self.position
        self.obs[i] = transition.obs
        self.next_obs[i] = transition.next_obs
        self.actions[i] = transition.action
        self.rewards[i] = transition.reward
        self.discounts[i] = transition.discount
        self.position = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """``batch_size`` transitions drawn uniformly with replacement by ``rng``.

        Returns:
            obs ``[B, *obs_shape]``, actions ``int64[B]``, rewards ``float32[B]``,
            discounts ``float32[B]``, next_obs ``[B, *obs_shape]``.
        """
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        index = rng.integers(0, self.size, size=batch_size)
        return {
            "obs": self.obs[index],
            "actions": self.actions[index],
            "rewards": self.rewards[index],
            "discounts": self.discounts[index],
            "next_obs": self.next_obs[index],
        }

    def state_dict(self) -> dict[str, Any]:
        """The filled part of the arrays and the write position (for a checkpoint)."""
        arrays = {k: getattr(self, k)[: self.size].copy() for k in _BUFFER_ARRAYS}
        return {"arrays": arrays, "position": self.position, "size": self.size}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` returned (the capacity must match)."""
        size = int(state["size"])
        if size > self.capacity:
            raise ValueError(f"checkpoint holds {size} transitions, capacity is {self.capacity}")
        for k in _BUFFER_ARRAYS:
            getattr(self, k)[:size] = state["arrays"][k]
        self.position, self.size = int(state["position"]), size


_BUFFER_ARRAYS = ("obs", "next_obs", "actions", "rewards", "discounts")


class DQNAgent:
    """DQN on one agent's observations: online and target networks, RMSprop, replay.

    Args:
        network: the online Q-network, ``obs[B, ...] -> float32[B, num_actions]``; the
            target network is a deep copy. Built by the caller (so that its seeded
            initialisation is the caller's business).
        num_actions: |A|.
        obs_shape: shape of one observation (for the replay buffer).
        config: the hyper-parameters (its ``device`` is where the networks live).
        replay_rng: the generator that samples minibatches (owned by the agent from now on).
        obs_dtype: dtype of the stored observations; the network gets them as they are
            (our networks cast uint8 to float themselves, so uint8 travels to the device).
    """

    def __init__(
        self,
        network: nn.Module,
        num_actions: int,
        obs_shape: tuple[int, ...],
        config: DQNConfig,
        replay_rng: np.random.Generator,
        obs_dtype: Any = np.uint8,
    ) -> None:
        self.config = config
        self.num_actions = int(num_actions)
        self.device = torch.device(config.device)
        self.online = network.to(self.device)
        if self.device.type == "cpu":
            # conv weights channels-last: oneDNN's kernels for that layout take an update of the
            # Catch 84 net from 19.9 to 13.2 ms (its first conv's weight gradient 6x faster:
            # docs/speed.md, "The update, profiled"); other summation orders, learning checked
            # in docs/results/dqn_channels_last_agreement.md. A no-op for networks without convs.
            self.online.to(memory_format=torch.channels_last)
        self.target = copy.deepcopy(self.online).requires_grad_(False)
        self.optimizer = RMSprop(  # torch's, bit for bit, without its slow square roots of zeros
            self.online.parameters(),
            lr=config.learning_rate,
            alpha=config.rms_alpha,
            eps=config.rms_eps,
            momentum=config.momentum,
            foreach=True,  # one fused kernel per op over all parameters: most of an update's cost otherwise
        )
        self.buffer = ReplayBuffer(config.buffer_size, obs_shape, obs_dtype)
        self.replay_rng = replay_rng
        self.epsilon = config.epsilon_schedule()
        self.steps = 0
        """The agent's clock: the ticks of the transitions observed so far (one each by
        default, so the transitions observed; see :meth:`observe`)."""
        self.updates = 0
        """Gradient steps taken so far."""
        self._numpy_q = numpy_q_function(self.online)
        """The online network's forward pass in numpy (None: acting goes through torch)."""
        self._numpy_update = numpy_update_function(self.online, self.target, self.optimizer, config.huber_delta)
        """The update in numpy, for the small dense low-agent network on the CPU (None: torch updates;
        :mod:`baselines.dqn.numpy_update`)."""

    def training_epsilon(self) -> float:
        """Epsilon of the agent's schedule at its current clock (:attr:`steps`)."""
        return self.epsilon(self.steps)

    def greedy(self, obs_batch: np.ndarray) -> np.ndarray:
        """``int64[B]``: argmax of the online network's Q-values (the first on ties) for ``obs[B, ...]``.

        The paper's networks on the CPU are evaluated in numpy
        (:mod:`baselines.dqn.numpy_forward`: a batch-1 act costs a fraction of torch's
        per-call overhead); any other network, or one on a GPU, goes through torch.
        """
        if self._numpy_q is not None:
            return self._numpy_q(obs_batch).argmax(axis=1)
        with torch.inference_mode():
            q = self.online(torch.as_tensor(obs_batch, device=self.device))
        return q.argmax(dim=1).cpu().numpy()

    def act(self, obs_batch: np.ndarray, epsilon: float, rng: np.random.Generator) -> np.ndarray:
        """Epsilon-greedy actions ``int64[B]`` for ``obs[B, ...]``.

        Draws exactly ``2 B`` values from ``rng`` per call (B uniforms, then B random
        actions), whatever ``epsilon`` is, so the stream never depends on the network.
        """
        batch = len(obs_batch)
        explore = rng.random(batch) < epsilon
        random_actions = rng.integers(0, self.num_actions, size=batch)
        if explore.all():  # skip the forward pass: nothing in it is random
            return random_actions
        return np.where(explore, random_actions, self.greedy(obs_batch))

    def observe(self, transition: Transition, ticks: int = 1) -> float | None:
        """Store ``transition`` and advance the clock by ``ticks``, doing the syncs and updates due.

        In the order of SB3's DQN for a single env: the target network is synced every
        ``target_update`` ticks of the clock (before that tick's update), then one gradient
        step is taken every ``train_freq`` ticks once the clock is past ``learning_starts``.
        With the default ``ticks=1`` the clock counts transitions (each agent's own steps).

        ``ticks=k`` credits this one transition with k ticks (e.g. a k-step SMDP interval
        on a clock of env steps): the transition is stored once (the replay buffer counts
        transitions), then for each tick ``t`` in ``steps + 1 .. steps + k``, in order, the
        target is synced if ``t`` is a multiple of ``target_update`` and a gradient step is
        taken if ``t > learning_starts`` and ``t`` is a multiple of ``train_freq``: with
        train_freq 4 and ticks 16, four gradient steps. The epsilon schedule
        (:meth:`training_epsilon`) reads the same clock. ``ticks=1`` is exactly the plain
        step (a sync does not read the buffer, so syncing after storing changes nothing).

        Returns the loss of the last gradient step taken, or None if none was.

        Raises:
            ValueError: ``ticks`` is not an int >= 1.
        """
        if isinstance(ticks, bool) or not isinstance(ticks, numbers.Integral) or ticks < 1:
            raise ValueError(f"ticks must be an int >= 1, got {ticks!r}")
        start = self.steps
        self.steps = start + int(ticks)
        self.buffer.add(transition)
        config, loss = self.config, None
        for tick in range(start + 1, self.steps + 1):
            if tick % config.target_update == 0:
                self.sync_target()
            if tick > config.learning_starts and tick % config.train_freq == 0:
                loss = self.update()
        return loss

    def sync_target(self) -> None:
        """Copy the online weights into the target network."""
        self.target.load_state_dict(self.online.state_dict())

    def update(self) -> float:
        """One gradient step on a minibatch; returns the loss.

        The Huber loss between ``Q(s, a)`` and ``r + discount * max_a' Q_target(s', a')``
        (vanilla DQN: the target network both selects and evaluates), in torch, or in numpy
        for the Catch low agent's small dense network (:mod:`baselines.dqn.numpy_update`: the
        same update, a fraction of torch's per-call overhead). Denormals are flushed
        to zero for the step (:mod:`baselines.dqn.denormals`: RMSprop's square averages reach
        them, and the CPU computes them slowly).
        """
        with flushed_denormals():
            return self._update()

    def _update(self) -> float:
        batch = self.buffer.sample(self.config.batch_size, self.replay_rng)
        if self._numpy_update is not None:
            loss = self._numpy_update(batch)
            self.updates += 1
            return loss
        dev = self.device
        obs = torch.from_numpy(batch["obs"]).to(dev)
        next_obs = torch.from_numpy(batch["next_obs"]).to(dev)
        actions = torch.from_numpy(batch["actions"]).to(dev)
        rewards = torch.from_numpy(batch["rewards"]).to(dev)
        discounts = torch.from_numpy(batch["discounts"]).to(dev)
        with torch.no_grad():
            target = rewards + discounts * self.target(next_obs).max(dim=1).values
        q = self.online(obs).gather(1, actions[:, None]).squeeze(1)
        loss = F.huber_loss(q, target, delta=self.config.huber_delta)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        self.updates += 1
        return float(loss.detach())

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue exactly: networks, optimizer, replay, counters, replay RNG."""
        return {
            "online": {k: v.cpu() for k, v in self.online.state_dict().items()},
            "target": {k: v.cpu() for k, v in self.target.state_dict().items()},
            "optimizer": _to_cpu(self.optimizer.state_dict()),
            "buffer": self.buffer.state_dict(),
            "replay_rng": self.replay_rng.bit_generator.state,
            "steps": self.steps,
            "updates": self.updates,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` returned."""
        self.online.load_state_dict(state["online"])
        self.target.load_state_dict(state["target"])
        self.optimizer.load_state_dict(state["optimizer"])  # moves its tensors to the params' device
        self.buffer.load_state_dict(state["buffer"])
        self.replay_rng.bit_generator.state = state["replay_rng"]
        self.steps, self.updates = int(state["steps"]), int(state["updates"])


def _to_cpu(tree: Any) -> Any:
    """A copy of a nested dict / list of tensors with every tensor on the CPU."""
    if isinstance(tree, torch.Tensor):
        return tree.detach().cpu().clone()
    if isinstance(tree, dict):
        return {k: _to_cpu(v) for k, v in tree.items()}
    if isinstance(tree, list | tuple):
        return type(tree)(_to_cpu(v) for v in tree)
    return tree
