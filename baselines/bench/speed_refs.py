"""The references ``soc-bench speed`` measures our code against, written here as plainly as possible.

- :class:`MiniCatchParallel` / :class:`MiniPacBoyParallel`: the same games as
  ``catch_v0`` / ``pac_boy_v0`` (the same agents, observations, rewards and episode ends)
  as bare ``pettingzoo.ParallelEnv`` subclasses: no checks, no aggregator objects, no
  core arrays, fresh numpy observations every step.
- :func:`numpy_catch_steps` / :func:`numpy_pac_boy_steps`: B games in the simplest numpy
  loop (state arrays, a fresh observation array each step, auto-reset by masks).
- :func:`write_bandwidth`: bytes/s of in-place writes (``ndarray.fill``) to a buffer of a
  given size, the ceiling of any env that rewrites its whole screen every step.
- :func:`make_sb3_dqn`: SB3's DQN with our network and our hyper-parameters on flat Catch
  (as in ``examples/compare_flat_dqn_sb3.py``).

They exist to be timed; the tests only check that they run.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from pettingzoo import ParallelEnv

from soc_envs.core import pac_boy_maze as maze


class MiniCatchParallel(ParallelEnv):
    """Catch with the SoC agents (``high_0`` the screen, ``low_0`` the box and the message), bare.

    Args:
        size: N.
        bbox: side of the low agent's box.
        asi: the high agent's decision interval.
    """

    metadata = {"name": "mini_catch"}

    def __init__(self, size: int = 24, bbox: int = 15, asi: int = 2) -> None:
        self.size, self.bbox, self.asi = size, min(bbox, size), asi
        self.possible_agents = ["high_0", "low_0"]
        self.rng = np.random.default_rng(0)

    def _observe(self) -> dict[str, np.ndarray]:
        n, k = self.size, self.bbox
        screen = np.zeros((1, n, n), dtype=np.uint8)
        screen[0, self.ball_y, self.ball_x] = 1
        screen[0, n - 1, self.paddle] = 1
        box = np.zeros(k * k + 3, dtype=np.uint8)
        r, c = self.ball_y - (n - k), self.ball_x - (self.paddle - k // 2)
        if 0 <= r < k and 0 <= c < k:
            box[r * k + c] = 1
        box[(k - 1) * k + k // 2] = 1
        box[k * k + self.message] = 1
        return {"high_0": screen, "low_0": box}

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Ball in a random top column, paddle in the middle."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.agents = list(self.possible_agents)
        self.ball_x, self.ball_y, self.paddle = int(self.rng.integers(self.size)), 0, self.size // 2
        self.t, self.message = 0, 1
        return self._observe(), {a: {} for a in self.agents}

    def step(self, actions: dict[str, int]) -> tuple[dict, dict, dict, dict, dict]:
        """Paddle moves, ball falls; +1 / -1 when it lands; the low agent's bonus for following the message."""
        seen = self.message
        if self.t % self.asi == 0:
            self.message = int(actions["high_0"])
        action = int(actions["low_0"])
        self.paddle = min(max(self.paddle + action - 1, 0), self.size - 1)
        self.ball_y += 1
        self.t += 1
        done = self.ball_y == self.size - 1
        flat = (1.0 if self.paddle == self.ball_x else -1.0) if done else 0.0
        rewards = {"high_0": flat, "low_0": flat + 0.1 * (action == seen)}
        terminations = {a: done for a in self.agents}
        truncations = {a: False for a in self.agents}
        obs = self._observe()
        infos = {a: {} for a in self.agents}
        if done:
            self.agents = []
        return obs, rewards, terminations, truncations, infos


class MiniPacBoyParallel(ParallelEnv):
    """Pac-Boy with the SoC agents (a fruit agent per present fruit, two ghost agents), bare.

    Observations are local-state indices (fruit agents: Pac-Boy's cell; ghost agents:
    ``pacboy * 76 + ghost``); actions are votes, the majority wins (ties: the lowest action).
    """

    metadata = {"name": "mini_pac_boy"}

    def __init__(self, max_steps: int = 300) -> None:
        self.max_steps = max_steps
        self.possible_agents = [f"fruit_{i}" for i in range(maze.NUM_FRUITS)] + ["ghost_0", "ghost_1"]
        self.rng = np.random.default_rng(0)

    def _observe(self) -> dict[str, int]:
        obs = {a: self.pacboy for a in self.agents if a[0] == "f"}
        for j, ghost in enumerate(self.ghosts):
            obs[f"ghost_{j}"] = self.pacboy * maze.NUM_CELLS + ghost
        return obs

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Each fruit cell holds a fruit with probability 0.5; ghosts at their starts."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        present = self.rng.random(maze.NUM_FRUITS) < 0.5
        self.fruit_at = {int(maze.FRUIT_CELLS[i]): f"fruit_{i}" for i in np.flatnonzero(present)}
        self.agents = [f"fruit_{i}" for i in np.flatnonzero(present)] + ["ghost_0", "ghost_1"]
        self.pacboy, self.ghosts, self.t = int(maze.PACBOY_START), [int(g) for g in maze.GHOST_STARTS], 0
        return self._observe(), {a: {} for a in self.agents}

    def step(self, actions: dict[str, int]) -> tuple[dict, dict, dict, dict, dict]:
        """Majority vote moves Pac-Boy, ghosts move at random; fruit +1 to its agent, contact -10 to the ghost's."""
        votes = [0, 0, 0, 0]
        for agent in self.agents:
            votes[actions[agent]] += 1
        old = self.pacboy
        self.pacboy = int(maze.MOVE[old, votes.index(max(votes))])
        rewards = {a: 0.0 for a in self.agents}
        for j, ghost in enumerate(self.ghosts):
            moved = int(maze.NEIGHBOURS[ghost, int(self.rng.integers(maze.NEIGHBOUR_COUNT[ghost]))])
            self.ghosts[j] = moved
            if moved == self.pacboy or (moved == old and ghost == self.pacboy):
                rewards[f"ghost_{j}"] = -10.0
        eaten = self.fruit_at.pop(self.pacboy, None)
        if eaten is not None:
            rewards[eaten] = 1.0
        self.t += 1
        over = not self.fruit_at
        truncated = self.t >= self.max_steps and not over
        terminations = {a: over or a == eaten for a in self.agents}
        truncations = {a: truncated for a in self.agents}
        infos = {a: {} for a in self.agents}
        self.agents = [] if over or truncated else [a for a in self.agents if a != eaten]
        return self._observe(), rewards, terminations, truncations, infos


def numpy_catch_steps(num_envs: int, size: int, steps: int, seed: int = 0) -> int:
    """Step B Catch games ``steps`` times in plain numpy (fresh ``uint8[B, N, N]`` screens); returns env steps."""
    rng = np.random.default_rng(seed)
    b, n = num_envs, size
    rows = np.arange(b)
    ball_x, ball_y, paddle = rng.integers(0, n, b), np.zeros(b, np.int64), np.full(b, n // 2)
    actions = rng.integers(0, 3, (steps, b))
    for t in range(steps):
        paddle = np.clip(paddle + actions[t] - 1, 0, n - 1)
        ball_y = ball_y + 1
        landed = ball_y == n - 1
        reward = np.where(landed, np.where(paddle == ball_x, 1.0, -1.0), 0.0)  # noqa: F841 - part of the work
        screen = np.zeros((b, n, n), dtype=np.uint8)
        screen[rows, ball_y, ball_x] = 1
        screen[rows, n - 1, paddle] = 1
        if landed.any():
            ball_x = np.where(landed, rng.integers(0, n, b), ball_x)
            ball_y = np.where(landed, 0, ball_y)
            paddle = np.where(landed, n // 2, paddle)
    return steps * b


def numpy_pac_boy_steps(num_envs: int, steps: int, seed: int = 0, max_steps: int = 300) -> int:
    """Step B Pac-Boy games ``steps`` times in plain numpy (observations ``int64[B, 77]``); returns env steps."""
    rng = np.random.default_rng(seed)
    b = num_envs
    rows = np.arange(b)
    fruits = rng.random((b, maze.NUM_FRUITS)) < 0.5
    pac = np.full(b, maze.PACBOY_START)
    ghosts = np.broadcast_to(maze.GHOST_STARTS, (b, maze.NUM_GHOSTS)).copy()
    t = np.zeros(b, np.int64)
    for _ in range(steps):
        old = pac
        pac = maze.MOVE[pac, rng.integers(0, 4, b)]
        pick = (rng.random((b, maze.NUM_GHOSTS)) * maze.NEIGHBOUR_COUNT[ghosts]).astype(np.int64)
        moved = maze.NEIGHBOURS[ghosts, pick]
        contact = (moved == pac[:, None]) | ((moved == old[:, None]) & (ghosts == pac[:, None]))
        ghosts = moved
        slot = maze.FRUIT_OF_CELL[pac]
        eaten = (slot >= 0) & fruits[rows, np.maximum(slot, 0)]
        fruits[rows[eaten], slot[eaten]] = False
        reward = eaten - 10.0 * contact.sum(axis=1)  # noqa: F841 - part of the work
        obs = np.concatenate([np.broadcast_to(pac[:, None], (b, maze.NUM_FRUITS)), pac[:, None] * 76 + ghosts], 1)
        del obs
        t += 1
        done = ~fruits.any(axis=1) | (t >= max_steps)
        if done.any():
            fruits[done] = rng.random((int(done.sum()), maze.NUM_FRUITS)) < 0.5
            pac = np.where(done, maze.PACBOY_START, pac)
            ghosts[done] = maze.GHOST_STARTS
            t[done] = 0
    return steps * b


def write_bandwidth(num_bytes: int, seconds: float) -> float:
    """Bytes/s of ``ndarray.fill`` on a ``uint8[num_bytes]`` buffer (in place), best of repeated timings."""
    buffer = np.zeros(num_bytes, dtype=np.uint8)
    buffer.fill(1)  # touch every page first
    best, deadline, value = math.inf, time.perf_counter() + seconds, 0
    repeats = max(1, int(2**22 // max(num_bytes, 1)))  # time >= about 4 MB per sample
    while time.perf_counter() < deadline or best == math.inf:
        start = time.perf_counter()
        for _ in range(repeats):
            value ^= 1
            buffer.fill(value)
        best = min(best, (time.perf_counter() - start) / repeats)
    return num_bytes / best


def make_sb3_dqn(config: Any, size: int, seed: int, exploration_fraction: float = 0.1) -> Any:
    """SB3's DQN on flat Catch with our network (``PaperConvTrunk``, ``net_arch=[]``) and ``config`` 's settings.

    Also ``examples/compare_flat_dqn_sb3.py``'s SB3 agent. SB3 anneals epsilon over
    ``exploration_fraction`` of the ``total_timesteps`` it is given, so a caller that
    wants ours (``config.epsilon_anneal_steps``) passes that over its run's length; the
    speed benchmark times the steady state with epsilon fixed, where it does not matter.
    """
    import torch
    from stable_baselines3 import DQN

    from baselines.sb3.extractors import PaperConvExtractor
    from soc_envs.envs.flat import CatchFlatEnv

    return DQN(
        "MlpPolicy",
        CatchFlatEnv(size=size),
        learning_rate=config.learning_rate,
        buffer_size=config.buffer_size,
        learning_starts=config.learning_starts,
        batch_size=config.batch_size,
        tau=1.0,
        gamma=config.gamma,
        train_freq=config.train_freq,
        gradient_steps=1,
        target_update_interval=config.target_update,
        exploration_fraction=exploration_fraction,
        exploration_initial_eps=config.epsilon_initial,
        exploration_final_eps=config.epsilon_final,
        max_grad_norm=math.inf,  # ours does not clip gradients (SB3's default clips at 10)
        policy_kwargs={
            "net_arch": [],
            "normalize_images": False,
            "features_extractor_class": PaperConvExtractor,
            "optimizer_class": torch.optim.RMSprop,
            "optimizer_kwargs": {
                "alpha": config.rms_alpha,
                "eps": config.rms_eps,
                "momentum": config.momentum,
                "foreach": True,
            },
        },
        seed=seed,
        device="cpu",
        verbose=0,
    )
