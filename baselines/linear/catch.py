"""A linear Q-learning baseline for Catch, on the SoC agents' observations concatenated.

The paper's linear baseline is for Pac-Boy only (:mod:`baselines.linear.pac_boy`), where the
features are the local states of all SoC agents, concatenated. This is its Catch
counterpart, built the same way **(decided)**: the high agent's N x N screen pixels, then
the low agent's ``bbox`` x ``bbox`` box (the bottom rows centred on the paddle,
:func:`soc_envs.core.catch.bounding_box`; bbox = min(15, N)). A state has three or four
active features: the ball's and the paddle's pixels on the screen, the paddle's pixel in
the box (always on: it acts as a bias) and, when the ball is inside the box, the ball's
pixel there, which encodes the ball's position *relative to the paddle*. Weights:
``float64[N*N + bbox*bbox, 3]``; Q(s, a) is the sum of the active rows, computed from the
active indices, never as a dense product.

The features are read off the flat screen (the ball is the lit pixel above the bottom
row), so :meth:`LinearQCatch.act` works on ``soc_envs/Catch-v0`` observations. On a
terminal screen, where the ball has reached the bottom row beside the paddle, the two
cannot be told apart; no decision is taken there.

Hyper-parameters **(decided**, the paper has none for Catch): learning rate 0.02 (the better
of 0.005 and 0.02 in a 3-seed check at 50k steps), Catch's gamma 0.99 and Catch's
exploration, epsilon 1 -> 0.01 over 10k steps. One online semi-gradient Q-learning update
per step: ``delta = r + gamma max_a' Q(s', a') - Q(s, a)`` (just ``r`` when the episode
terminated), then ``w[f, a] += lr * delta`` for each active f of s. Evaluation is greedy,
ties random. Measured on Catch 24 (docs/learners_linear.md): greedy scores go from -0.91
(random) to -0.55 after 20k steps and -0.22 to -0.33 after 100k (seeds 0-2), far below the DQNs.

Catch parameters: the fields of :class:`soc_envs.core.catch.CatchConfig` as keywords
(``LinearQCatch(seed=0, size=24)``), made into one config (``learner.catch``) that the
training and the evaluation env are built from; the flat game uses ``size`` and
``max_steps``, the features ``bbox``.

Seeding (:class:`baselines.common.seeding.SeedStreams`, names in :data:`LinearQCatch.STREAMS`):
``env`` (the training env's reset seed), ``explore`` (training epsilon-greedy draws and
ties) and ``act`` (:meth:`LinearQCatch.act`). Evaluation phase k plays on its own env reset
with :func:`~baselines.common.seeding.evaluation_seed` (base
:func:`~baselines.common.seeding.default_eval_seed_base`, shared by every learner), ties
from :func:`~baselines.common.seeding.evaluation_generator`. :meth:`LinearQCatch.save` writes
a :func:`baselines.common.checkpoint.save_checkpoint` file (weights, the env mid-episode as
its ``state_dict``, generator states, counters; loading runs no code from the file);
training after :meth:`LinearQCatch.load` equals training without the interruption, bit for
bit. A truncated file or another learner's checkpoint raises ``CheckpointError``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from baselines.common.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from baselines.common.checks import check_epsilon, check_gamma, check_lr
from baselines.common.evaluation import evaluate_flat
from baselines.common.exploration import LinearSchedule
from baselines.common.learner import EvalResult, Learner
from baselines.common.seeding import SeedStreams, default_eval_seed_base, evaluation_generator, evaluation_seed
from soc_envs.core._validate import check_int
from soc_envs.envs.catch import catch_config
from soc_envs.envs.flat import CatchFlatEnv


class LinearQCatch(Learner):
    """Linear Q-learning on the pixels of flat Catch (``soc_envs/Catch-v0``).

    Args:
        seed: the root of every random stream (:data:`STREAMS`).
        lr: learning rate in (0, 1] (decided: 0.02).
        gamma: discount in [0, 1] (paper's Catch gamma: 0.99).
        epsilon_initial, epsilon_final: exploration at the start and after the anneal.
        epsilon_anneal_steps: training steps of the linear anneal (paper's Catch: 10k).
        **catch: the Catch parameters (fields of :class:`~soc_envs.core.catch.CatchConfig`,
            e.g. ``size``, N >= 5).
    """

    name = "linear_catch"
    STREAMS = ("env", "explore", "act")

    def __init__(
        self,
        seed: int = 0,
        lr: float = 0.02,
        gamma: float = 0.99,
        epsilon_initial: float = 1.0,
        epsilon_final: float = 0.01,
        epsilon_anneal_steps: int = 10_000,
        **catch: Any,
    ) -> None:
        super().__init__(seed)
        self.catch = catch_config(**catch)
        self._kwargs = {
            "seed": seed,
            "lr": check_lr("lr", lr),
            "gamma": check_gamma(gamma),
            "epsilon_initial": check_epsilon("epsilon_initial", epsilon_initial),
            "epsilon_final": check_epsilon("epsilon_final", epsilon_final),
            "epsilon_anneal_steps": check_int("epsilon_anneal_steps", epsilon_anneal_steps, minimum=0),
        }
        k = self._kwargs
        self.lr, self.gamma = k["lr"], k["gamma"]
        self.schedule = LinearSchedule(k["epsilon_initial"], k["epsilon_final"], k["epsilon_anneal_steps"])
        self.env = CatchFlatEnv(config=self.catch)
        self.eval_env = CatchFlatEnv(config=self.catch)
        self.size, self.bbox = self.catch.size, self.catch.bbox
        num_features = self.size * self.size + self.bbox * self.bbox
        self.weights = np.zeros((num_features, int(self.env.action_space.n)), dtype=np.float64)
        streams = SeedStreams(self.seed, self.STREAMS)
        self.explore_rng = streams.generator("explore")
        self.act_rng = streams.generator("act")
        self.eval_seed_base = default_eval_seed_base(self.seed)
        self.eval_phase = 0
        obs, _ = self.env.reset(seed=streams.int_seed("env"))
        self._features = self.features(obs)

    # -- the value function ------------------------------------------------------------------
    def features(self, observation: np.ndarray) -> np.ndarray:
        """int64[k], k in {2, 3, 4}: the distinct active feature indices of a screen ``uint8[1, N, N]``.

        Screen pixels are features ``0 .. N*N - 1`` (row-major); box pixels follow, at
        ``N*N + row * bbox + column`` in box coordinates.
        """
        n, k = self.size, self.bbox
        screen = observation.reshape(n, n)
        lit = np.flatnonzero(screen)
        paddle = int(np.flatnonzero(screen[n - 1])[0])
        box_paddle = n * n + (k - 1) * k + k // 2
        above = lit[lit < n * (n - 1)]
        if len(above) == 0:  # the ball is in the bottom row: the episode has ended
            return np.append(lit, box_paddle)
        ball_row, ball_col = divmod(int(above[0]), n)
        box_row, box_col = ball_row - (n - k), ball_col - paddle + k // 2
        if box_row >= 0 and 0 <= box_col < k:
            return np.append(lit, (n * n + box_row * k + box_col, box_paddle))
        return np.append(lit, box_paddle)

    def q_values(self, observation: np.ndarray) -> np.ndarray:
        """float64[3]: Q(s, a) for a screen ``uint8[1, N, N]``."""
        return self.weights[self.features(observation)].sum(axis=0)

    def _greedy(self, q: np.ndarray, rng: np.random.Generator) -> int:
        best = np.flatnonzero(q == q.max())
        return int(best[0]) if len(best) == 1 else int(best[rng.integers(len(best))])

    def _epsilon_greedy(self, q: np.ndarray, epsilon: float, rng: np.random.Generator) -> int:
        # always two draws, so the stream does not depend on the weights
        explore, random_action = rng.random() < epsilon, int(rng.integers(len(q)))
        return random_action if explore else self._greedy(q, rng)

    # -- Learner -----------------------------------------------------------------------------
    def train(self, steps: int) -> None:
        """Run ``steps`` training env steps with one Q-learning update each."""
        steps = check_int("steps", steps, minimum=0)
        env, weights, lr, gamma = self.env, self.weights, self.lr, self.gamma
        features = self._features
        for _ in range(steps):
            q = weights[features].sum(axis=0)
            action = self._epsilon_greedy(q, self.schedule(self.env_steps), self.explore_rng)
            obs, reward, terminated, truncated, _ = env.step(action)
            next_features = self.features(obs)
            target = reward if terminated else reward + gamma * weights[next_features].sum(axis=0).max()
            weights[features, action] += lr * (target - q[action])  # the features are distinct
            if terminated or truncated:
                next_features = self.features(env.reset()[0])
            features = next_features
            self.env_steps += 1
        self._features = features

    def act(self, observation: np.ndarray, explore: bool = False) -> int:
        """The action for a flat screen ``uint8[1, N, N]``: greedy, or epsilon-greedy at the training epsilon."""
        observation = np.asarray(observation)
        if observation.shape != self.env.observation_space.shape:
            raise ValueError(f"observation must have shape {self.env.observation_space.shape}, got {observation.shape}")
        epsilon = self.schedule(self.env_steps) if explore else 0.0
        return self._epsilon_greedy(self.q_values(observation), epsilon, self.act_rng)

    def evaluate(self, steps: int) -> EvalResult:
        """Play ``steps`` greedy steps (random ties) on the evaluation env."""
        steps = check_int("steps", steps, minimum=1)
        seed = evaluation_seed(self.eval_seed_base, self.eval_phase)
        self.eval_phase += 1
        rng = evaluation_generator(seed)
        return evaluate_flat(self.eval_env, lambda obs: self._greedy(self.q_values(obs), rng), steps, seed)

    def save(self, path: str | Path) -> None:
        """Write the weights, the env mid-episode, every generator and counter (one checkpoint, atomically)."""
        state = {
            "kwargs": {**self._kwargs, **dataclasses.asdict(self.catch)},
            "weights": self.weights,
            "env": self.env.state_dict(),
            "features": self._features,
            "explore_rng": self.explore_rng.bit_generator.state,
            "act_rng": self.act_rng.bit_generator.state,
            "eval_phase": self.eval_phase,
            "env_steps": self.env_steps,
        }
        save_checkpoint(path, self.name, state)

    @classmethod
    def load(cls, path: str | Path) -> LinearQCatch:
        """Rebuild a learner written by :meth:`save`.

        Raises:
            CheckpointError: the file is missing, truncated, corrupted or another learner's.
        """
        state = load_checkpoint(path, cls.name)
        try:
            learner = cls(**state["kwargs"])
            weights = np.asarray(state["weights"], dtype=np.float64)
            if weights.shape != learner.weights.shape:
                raise ValueError(f"weights of shape {weights.shape}, expected {learner.weights.shape}")
            learner.weights = weights.copy()
            learner.env.load_state_dict(state["env"])
            learner._features = np.asarray(state["features"], dtype=np.int64)
            learner.explore_rng.bit_generator.state = state["explore_rng"]
            learner.act_rng.bit_generator.state = state["act_rng"]
            learner.eval_phase, learner.env_steps = int(state["eval_phase"]), int(state["env_steps"])
        except (KeyError, TypeError, ValueError) as error:
            raise CheckpointError(
                f"{path}: not a valid {cls.name} checkpoint ({type(error).__name__}: {error})"
            ) from None
        return learner
