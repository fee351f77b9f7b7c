"""Flat DQN on Catch for several seeds trained at once, in one process (``flat_dqn_seeds``).

:class:`FlatDQNCatchSeeds` runs S copies of :class:`baselines.dqn.catch.FlatDQNCatch`
side by side: seed ``seed + i`` has its own flat Catch env, exploration stream, replay
buffer and network, derived from its seed exactly as ``FlatDQNCatch(seed=seed + i)``
derives them (same env reset seed, same initial weights, same replay and exploration
generators, same evaluation seeds). The S networks are one
:class:`~baselines.dqn.stacked.agent.StackedDQNAgent`, so acting and every update are one batched
pass for all seeds: that is where running seeds together saves time.

Seed i of a run of S seeds is bit for bit seed i of a run of one seed (tested). Against
``FlatDQNCatch`` itself it agrees to float32 rounding (other conv kernels, see
:mod:`baselines.dqn.stacked.network`), so the two are not interchangeable bit for bit.

Learner interface: ``train(steps)`` runs ``steps`` env steps *per seed* (``env_steps``
counts per seed too); ``act`` returns ``int64[S]`` (one action per seed);
``evaluate(steps)`` evaluates every seed as ``FlatDQNCatch.evaluate`` would and returns
their mean score, with each seed's score in ``extra["score_seed<k>"]``
(:meth:`evaluate_seeds` gives the S results). ``save`` / ``load`` continue exactly.
"""

from __future__ import annotations

import dataclasses
import pickle
from pathlib import Path
from typing import Any

import numpy as np
import torch

from baselines.common.atomic import atomic_writer
from baselines.common.evaluation import evaluate_flat
from baselines.common.learner import EvalResult, Learner
from baselines.dqn.agent import DQNConfig
from baselines.dqn.catch import (  # FlatDQNCatch's stream ids
    _ACT,
    _ENV,
    _EVAL,
    _EXPLORE,
    _INIT,
    _REPLAY,
    EVAL_EPSILON,
    _generator,
    _int_seed,
    _seeded,
)
from baselines.dqn.networks import PaperQNetwork
from baselines.dqn.stacked.agent import StackedDQNAgent
from soc_envs.core._validate import check_int
from soc_envs.envs.flat import CatchFlatEnv

_FORMAT = "baselines.dqn.stacked.learner/1"


class FlatDQNCatchSeeds(Learner):
    """Flat DQN on Catch, seeds ``seed .. seed + num_seeds - 1`` trained together.

    Args:
        size: N, the screen side.
        seed: the first seed.
        num_seeds: S >= 1.
        config: DQN hyper-parameters, shared by every seed.
        device: overrides ``config.device``.
        seed_chunk: seeds per batched pass of the update (see
            :class:`~baselines.dqn.stacked.agent.StackedDQNAgent`; None: its default). The
            results are the same bits whatever it is.
    """

    name = "flat_dqn_seeds"

    def __init__(
        self,
        size: int = 24,
        seed: int = 0,
        num_seeds: int = 1,
        config: DQNConfig | None = None,
        device: str | None = None,
        seed_chunk: int | None = None,
    ) -> None:
        super().__init__(check_int("seed", seed, minimum=0))
        self.num_seeds = check_int("num_seeds", num_seeds, minimum=1)
        self.seeds = [self.seed + i for i in range(self.num_seeds)]
        self._kwargs = {
            "size": size,
            "seed": seed,
            "num_seeds": num_seeds,
            "config": config,
            "device": device,
            "seed_chunk": seed_chunk,
        }
        config = DQNConfig() if config is None else config
        self.config = config if device is None else dataclasses.replace(config, device=device)
        self.envs = [CatchFlatEnv(size=size) for _ in self.seeds]
        self.eval_env = CatchFlatEnv(size=size)
        shape = self.envs[0].observation_space.shape
        actions = int(self.envs[0].action_space.n)
        # agent index 1 and the streams of FlatDQNCatch(seed=s): the same networks and generators
        networks = [_seeded(lambda: PaperQNetwork(shape, actions), _int_seed(s, 1, _INIT)) for s in self.seeds]
        replay = [_generator(s, 1, _REPLAY) for s in self.seeds]
        self.agent = StackedDQNAgent(networks, actions, shape, self.config, replay, seed_chunk=seed_chunk)
        self.explore_rngs = [_generator(s, 1, _EXPLORE) for s in self.seeds]
        self._act_rngs = [_generator(s, 0, _ACT) for s in self.seeds]
        self.eval_seed_bases = [_int_seed(s, 0, _EVAL) % 2**31 for s in self.seeds]
        self.eval_phase = 0
        first = [env.reset(seed=_int_seed(s, 0, _ENV))[0] for env, s in zip(self.envs, self.seeds, strict=True)]
        self._obs = np.stack(first)
        """uint8[S, 1, N, N]: each seed's current observation."""

    @property
    def networks(self) -> list[PaperQNetwork]:
        """The S online networks (views of the weights being trained)."""
        return self.agent.online_modules

    def train(self, steps: int) -> None:
        """Run ``steps`` env steps in every seed's env, storing each transition and learning as it goes."""
        steps = check_int("steps", steps, minimum=0)
        agent, gamma = self.agent, self.config.gamma
        rewards = np.zeros(self.num_seeds, dtype=np.float32)
        discounts = np.zeros(self.num_seeds, dtype=np.float32)
        for _ in range(steps):
            obs = self._obs
            actions = agent.act(obs, agent.training_epsilon(), self.explore_rngs)
            next_obs = np.empty_like(obs)
            following = np.empty_like(obs)
            for i, env in enumerate(self.envs):
                observation, reward, terminated, truncated, _ = env.step(int(actions[i]))
                next_obs[i] = observation
                rewards[i] = reward
                discounts[i] = 0.0 if terminated else gamma
                following[i] = env.reset()[0] if terminated or truncated else observation
            agent.observe(obs, actions, rewards, discounts, next_obs)
            self._obs = following
        self.env_steps += steps

    def act(self, observation: np.ndarray, explore: bool = False) -> np.ndarray:
        """``int64[S]``: each seed's action for ``observation`` (one ``uint8[1, N, N]`` for all, or ``[S, 1, N, N]``).

        Greedy, or with the current training epsilon when ``explore`` (each seed drawing
        from a stream of its own).
        """
        obs = np.asarray(observation)
        if obs.ndim == 3:
            obs = np.broadcast_to(obs, (self.num_seeds, *obs.shape))
        if obs.shape[0] != self.num_seeds or obs.ndim != 4:
            raise ValueError(f"observation must be [1, N, N] or [{self.num_seeds}, 1, N, N], got {obs.shape}")
        if not explore:
            return self.agent.greedy(np.ascontiguousarray(obs)[:, None])[:, 0]
        return self.agent.act(np.ascontiguousarray(obs), self.agent.training_epsilon(), self._act_rngs)

    def evaluate_seeds(self, steps: int) -> list[EvalResult]:
        """One evaluation phase per seed, each as ``FlatDQNCatch(seed=s).evaluate(steps)`` plays it."""
        phase = self.eval_phase
        self.eval_phase += 1
        results = []
        for i, base in enumerate(self.eval_seed_bases):
            env_seed = base + phase
            rng = np.random.default_rng([env_seed, 1])  # as _CatchDQNLearner._next_eval_streams
            policy = lambda obs, i=i, rng=rng: self.agent.act_seed(i, obs, EVAL_EPSILON, rng)  # noqa: E731
            results.append(evaluate_flat(self.eval_env, policy, steps, env_seed))
        return results

    def evaluate(self, steps: int) -> EvalResult:
        """The mean of :meth:`evaluate_seeds` over seeds; each seed's score in ``extra["score_seed<k>"]``."""
        results = self.evaluate_seeds(steps)
        return EvalResult(
            score=float(np.mean([r.score for r in results])),
            steps_per_episode=float(np.mean([r.steps_per_episode for r in results])),
            episodes=int(sum(r.episodes for r in results)),
            extra={f"score_seed{s}": r.score for s, r in zip(self.seeds, results, strict=True)},
        )

    def save(self, path: str | Path) -> None:
        """Write everything needed to continue exactly (one pickle, written atomically)."""
        checkpoint = {
            "format": _FORMAT,
            "learner": self.name,
            "kwargs": self._kwargs,
            "env_steps": self.env_steps,
            "eval_phase": self.eval_phase,
            "agent": self.agent.state_dict(),
            "explore_rngs": [rng.bit_generator.state for rng in self.explore_rngs],
            "act_rngs": [rng.bit_generator.state for rng in self._act_rngs],
            "envs": self.envs,
            "obs": self._obs,
        }
        with atomic_writer(path, "wb") as handle:
            pickle.dump(checkpoint, handle, protocol=pickle.HIGHEST_PROTOCOL)

    @classmethod
    def load(cls, path: str | Path, device: str | None = None) -> FlatDQNCatchSeeds:
        """Rebuild a learner written by :meth:`save` (optionally on another ``device``)."""
        with open(path, "rb") as f:
            checkpoint: dict[str, Any] = pickle.load(f)  # noqa: S301 - our own checkpoint format
        if checkpoint.get("format") != _FORMAT or checkpoint.get("learner") != cls.name:
            raise ValueError(f"{path} is not a {cls.name} checkpoint ({checkpoint.get('learner')!r})")
        kwargs = dict(checkpoint["kwargs"])
        if device is not None:
            kwargs["device"] = device
        learner = cls(**kwargs)
        learner.env_steps, learner.eval_phase = checkpoint["env_steps"], checkpoint["eval_phase"]
        learner.agent.load_state_dict(checkpoint["agent"])
        for rng, state in zip(learner.explore_rngs, checkpoint["explore_rngs"], strict=True):
            rng.bit_generator.state = state
        for rng, state in zip(learner._act_rngs, checkpoint["act_rngs"], strict=True):
            rng.bit_generator.state = state
        learner.envs, learner._obs = checkpoint["envs"], checkpoint["obs"]
        return learner


def seed_weights(learner: FlatDQNCatchSeeds, index: int) -> list[torch.Tensor]:
    """Seed ``index`` 's online weights, in ``PaperQNetwork.state_dict()`` order (copies)."""
    return [t.detach().clone() for t in learner.networks[index].state_dict().values()]
