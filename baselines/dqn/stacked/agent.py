"""DQN on S seeds at once: S online / target networks, optimizers and replay buffers as stacked arrays.

:class:`StackedDQNAgent` is :class:`baselines.dqn.agent.DQNAgent` with a leading seed axis S:
seed s has its own :class:`~baselines.dqn.networks.PaperQNetwork`, target network, RMSprop
state, replay buffer and replay generator, and every seed observes one transition per
call (the seeds run in lockstep, so their clocks, schedules and buffer positions agree).
The S networks are one :class:`~baselines.dqn.stacked.network.StackedQNetwork`: one batched matmul
per layer serves every seed, and the update runs without autograd.

Seed s of a stack follows exactly the rules of ``DQNAgent`` (the same schedule of target
syncs and updates, the same draws from its replay and exploration generators), and gives
the same bits whatever S is (tested); it does not give ``DQNAgent``'s bits, whose
``nn.Conv2d`` kernels sum in another order (tested to float32 tolerance).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from baselines.dqn.agent import DQNConfig
from baselines.dqn.networks import PaperQNetwork
from baselines.dqn.stacked.network import FlatRMSprop, StackedQNetwork

_ARRAYS = ("obs", "next_obs", "actions", "rewards", "discounts")


class StackedReplay:
    """S ring buffers of transitions written in lockstep: arrays ``[S, capacity, ...]``.

    Args:
        num_seeds: S.
        capacity: transitions kept per seed.
        obs_shape: shape of one observation.
        obs_dtype: its dtype.
    """

    def __init__(self, num_seeds: int, capacity: int, obs_shape: tuple[int, ...], obs_dtype: Any = np.uint8) -> None:
        self.num_seeds, self.capacity = int(num_seeds), int(capacity)
        # np.zeros maps pages lazily: memory grows as the buffers fill
        self.obs = np.zeros((self.num_seeds, self.capacity, *obs_shape), dtype=obs_dtype)
        self.next_obs = np.zeros_like(self.obs)
        self.actions = np.zeros((self.num_seeds, self.capacity), dtype=np.int64)
        self.rewards = np.zeros((self.num_seeds, self.capacity), dtype=np.float32)
        self.discounts = np.zeros((self.num_seeds, self.capacity), dtype=np.float32)
        self.position = 0
        self.size = 0

    def add(
        self, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray, discounts: np.ndarray, next_obs: np.ndarray
    ) -> None:
        """Store one transition per seed (each argument has a leading axis S)."""
        i = self.position
        self.obs[:, i] = obs
        self.next_obs[:, i] = next_obs
        self.actions[:, i] = actions
        self.rewards[:, i] = rewards
        self.discounts[:, i] = discounts
        self.position = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int, rngs: Sequence[np.random.Generator]) -> dict[str, np.ndarray]:
        """``batch_size`` transitions per seed, seed s drawn by ``rngs[s]`` exactly as ``ReplayBuffer.sample`` draws.

        Returns:
            obs ``[S, B, *obs_shape]``, actions ``int64[S, B]``, rewards and discounts
            ``float32[S, B]``, next_obs ``[S, B, *obs_shape]``.
        """
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        index = np.stack([rng.integers(0, self.size, size=batch_size) for rng in rngs])
        seeds = np.arange(self.num_seeds)[:, None]
        return {name: getattr(self, name)[seeds, index] for name in _ARRAYS}

    def state_dict(self) -> dict[str, Any]:
        """The filled part of the arrays and the write position (for a checkpoint)."""
        arrays = {k: getattr(self, k)[:, : self.size].copy() for k in _ARRAYS}
        return {"arrays": arrays, "position": self.position, "size": self.size}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` returned (S and the capacity must match)."""
        size = int(state["size"])
        if size > self.capacity:
            raise ValueError(f"checkpoint holds {size} transitions, capacity is {self.capacity}")
        for k in _ARRAYS:
            getattr(self, k)[:, :size] = state["arrays"][k]
        self.position, self.size = int(state["position"]), size


class StackedDQNAgent:
    """DQN for S seeds in lockstep (see the module docs).

    Args:
        networks: the S online networks, built (and seeded) by the caller; their
            parameters become views of the stacked buffer, so they keep showing the
            trained weights.
        num_actions: |A|.
        obs_shape: (C, H, W) of one observation.
        config: the hyper-parameters, shared by every seed.
        replay_rngs: one minibatch generator per seed (owned by the agent from now on).
        obs_dtype: dtype of the stored observations.
        seed_chunk: seeds per batched pass of the update (None: 1 on the CPU, all S
            elsewhere). On the CPU the update is compute-bound and one seed's working set
            (about 1 MB for Catch 24) stays in the L2 cache: five seeds stacked in one pass
            took 8x one seed's time, one pass per seed 5x. Acting is always one pass.
    """

    def __init__(
        self,
        networks: Sequence[PaperQNetwork],
        num_actions: int,
        obs_shape: tuple[int, ...],
        config: DQNConfig,
        replay_rngs: Sequence[np.random.Generator],
        obs_dtype: Any = np.uint8,
        seed_chunk: int | None = None,
    ) -> None:
        if len(replay_rngs) != len(networks):
            raise ValueError(f"got {len(replay_rngs)} replay generators for {len(networks)} networks")
        self.config = config
        self.num_actions = int(num_actions)
        self.num_seeds = len(networks)
        self.device = torch.device(config.device)
        if seed_chunk is None:
            seed_chunk = 1 if self.device.type == "cpu" else len(networks)
        if not isinstance(seed_chunk, int) or seed_chunk < 1:
            raise ValueError(f"seed_chunk must be an int >= 1, got {seed_chunk!r}")
        self.seed_chunk = seed_chunk
        self.net = StackedQNetwork(list(networks), obs_shape, self.device)
        self.online_modules = list(networks)
        self.target_params = self.net.params.clone()
        self._online = self.net.views(self.net.params)
        self._target = self.net.views(self.target_params)
        self._grad = torch.zeros_like(self.net.params)
        self.optimizer = FlatRMSprop(
            self.net.params, config.learning_rate, config.rms_alpha, config.rms_eps, config.momentum
        )
        self.buffer = StackedReplay(self.num_seeds, config.buffer_size, obs_shape, obs_dtype)
        self.replay_rngs = list(replay_rngs)
        self.epsilon = config.epsilon_schedule()
        self.steps = 0
        """Transitions observed so far by each seed (the agents' common clock)."""
        self.updates = 0
        """Gradient steps taken so far by each seed."""

    def training_epsilon(self) -> float:
        """Epsilon of the schedule at the current step count (the same for every seed)."""
        return self.epsilon(self.steps)

    def q_values(self, obs: np.ndarray, seeds: slice | None = None) -> torch.Tensor:
        """Q-values ``float32[S', B, A]`` of ``obs`` (``[S', B, *obs_shape]``) for the seeds ``seeds`` (all: None)."""
        rows = slice(None) if seeds is None else seeds
        views = [v[rows] for v in self._online]
        with torch.inference_mode():
            return self.net.forward(views, torch.as_tensor(obs, device=self.device))

    def greedy(self, obs: np.ndarray, seeds: slice | None = None) -> np.ndarray:
        """``int64[S', B]``: argmax of each seed's Q-values (the first on ties)."""
        return self.q_values(obs, seeds).argmax(dim=2).cpu().numpy()

    def act(self, obs: np.ndarray, epsilon: float, rngs: Sequence[np.random.Generator]) -> np.ndarray:
        """Epsilon-greedy actions ``int64[S]``, one per seed, for ``obs`` (``[S, *obs_shape]``).

        Seed s draws from ``rngs[s]`` exactly what ``DQNAgent.act`` draws for a batch of
        one (a uniform, then a random action), whatever epsilon is; the forward pass is
        skipped when every seed explores.
        """
        draws = [(rng.random(1)[0] < epsilon, rng.integers(0, self.num_actions, size=1)[0]) for rng in rngs]
        explore = np.array([d[0] for d in draws])
        random_actions = np.array([d[1] for d in draws], dtype=np.int64)
        if explore.all():
            return random_actions
        return np.where(explore, random_actions, self.greedy(obs[:, None])[:, 0])

    def act_seed(self, seed: int, obs: np.ndarray, epsilon: float, rng: np.random.Generator) -> int:
        """Seed ``seed`` 's epsilon-greedy action for one observation (its network alone)."""
        explore, random_action = rng.random(1)[0] < epsilon, int(rng.integers(0, self.num_actions, size=1)[0])
        if explore:
            return random_action
        return int(self.greedy(obs[None, None], slice(seed, seed + 1))[0, 0])

    def observe(
        self, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray, discounts: np.ndarray, next_obs: np.ndarray
    ) -> np.ndarray | None:
        """Store one transition per seed; sync the targets and update when due (``DQNAgent.observe`` 's order).

        Returns the S losses (``float32[S]``) of the gradient step, or None if none was taken.
        """
        self.steps += 1
        if self.steps % self.config.target_update == 0:
            self.sync_target()
        self.buffer.add(obs, actions, rewards, discounts, next_obs)
        if self.steps > self.config.learning_starts and self.steps % self.config.train_freq == 0:
            return self.update()
        return None

    def sync_target(self) -> None:
        """Copy every online network into its target (one copy of the stacked buffer)."""
        self.target_params.copy_(self.net.params)

    def update(self) -> np.ndarray:
        """One gradient step per seed on its own minibatch; returns the S losses.

        The Huber loss between ``Q(s, a)`` and ``r + discount * max_a' Q_target(s', a')``,
        as in ``DQNAgent.update``.
        """
        batch = self.buffer.sample(self.config.batch_size, self.replay_rngs)
        dev = self.device
        tensors = {k: torch.from_numpy(v).to(dev) for k, v in batch.items()}
        losses = []
        with torch.no_grad():
            for lo in range(0, self.num_seeds, self.seed_chunk):
                rows = slice(lo, lo + self.seed_chunk)
                next_q = self.net.forward([v[rows] for v in self._target], tensors["next_obs"][rows])
                target = tensors["rewards"][rows] + tensors["discounts"][rows] * next_q.max(dim=2).values
                online, grad, delta = [v[rows] for v in self._online], self._grad[rows], self.config.huber_delta
                obs, actions = tensors["obs"][rows], tensors["actions"][rows]
                losses.append(self.net.loss_and_grad(online, obs, actions, target, delta, grad))
            self.optimizer.step(self._grad)
        self.updates += 1
        return torch.cat(losses).cpu().numpy()

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue exactly: weights, optimizer, replay, counters, replay RNGs."""
        return {
            "online": {"params": self.net.params.cpu().clone()},
            "target": {"params": self.target_params.cpu().clone()},
            "optimizer": self.optimizer.state_dict(),
            "buffer": self.buffer.state_dict(),
            "replay_rngs": [rng.bit_generator.state for rng in self.replay_rngs],
            "steps": self.steps,
            "updates": self.updates,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` returned (in place: the modules' views stay valid)."""
        self.net.params.copy_(state["online"]["params"])
        self.target_params.copy_(state["target"]["params"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.buffer.load_state_dict(state["buffer"])
        for rng, rng_state in zip(self.replay_rngs, state["replay_rngs"], strict=True):
            rng.bit_generator.state = rng_state
        self.steps, self.updates = int(state["steps"]), int(state["updates"])
