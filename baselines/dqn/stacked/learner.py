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

Seeding: seed s's streams are ``SeedStreams(s, FlatDQNCatch.STREAMS)``
(:mod:`baselines.common.seeding`), each used as ``FlatDQNCatch`` uses it; evaluation seeds
and generators are the shared ones (``default_eval_seed_base(s)``). Checkpoints are
:func:`baselines.common.checkpoint.save_checkpoint` files (the S envs as their
``state_dict``); a truncated file or another learner's raises ``CheckpointError``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import torch

from baselines.common.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from baselines.common.checks import check_epsilon
from baselines.common.evaluation import EVAL_EPSILON, evaluate_flat
from baselines.common.learner import EvalResult, Learner
from baselines.common.seeding import SeedStreams, default_eval_seed_base, evaluation_generator, evaluation_seed
from baselines.dqn.agent import DQNConfig, as_dqn_config
from baselines.dqn.catch import FLAT, FlatDQNCatch, dqn_config, plain_config, seeded
from baselines.dqn.networks import PaperQNetwork
from baselines.dqn.stacked.agent import StackedDQNAgent
from soc_envs.core._validate import check_int
from soc_envs.envs.catch import catch_config
from soc_envs.envs.flat import CatchFlatEnv


class FlatDQNCatchSeeds(Learner):
    """Flat DQN on Catch, seeds ``seed .. seed + num_seeds - 1`` trained together.

    Args:
        seed: the first seed.
        num_seeds: S >= 1.
        config: DQN hyper-parameters, shared by every seed.
        device: overrides ``config.device``.
        seed_chunk: seeds per batched pass of the update (see
            :class:`~baselines.dqn.stacked.agent.StackedDQNAgent`; None: its default). The
            results are the same bits whatever it is.
        eval_epsilon: exploration of the evaluation policy (default greedy).
        **catch: the Catch parameters (fields of :class:`~soc_envs.core.catch.CatchConfig`,
            e.g. ``size``), as for ``FlatDQNCatch``.
    """

    name = "flat_dqn_seeds"

    def __init__(
        self,
        seed: int = 0,
        num_seeds: int = 1,
        config: DQNConfig | None = None,
        device: str | None = None,
        seed_chunk: int | None = None,
        eval_epsilon: float = EVAL_EPSILON,
        **catch: Any,
    ) -> None:
        super().__init__(check_int("seed", seed, minimum=0))
        self.num_seeds = check_int("num_seeds", num_seeds, minimum=1)
        self.seeds = [self.seed + i for i in range(self.num_seeds)]
        self.catch = catch_config(**catch)
        self.eval_epsilon = check_epsilon("eval_epsilon", eval_epsilon)
        config = as_dqn_config(config)
        self._kwargs = {
            "eval_epsilon": self.eval_epsilon,
            "seed": seed,
            "num_seeds": num_seeds,
            "config": config,
            "device": device,
            "seed_chunk": seed_chunk,
        }
        self.config = dqn_config(config, device)
        self.envs = [CatchFlatEnv(config=self.catch) for _ in self.seeds]
        self.eval_env = CatchFlatEnv(config=self.catch)
        shape = self.envs[0].observation_space.shape
        actions = int(self.envs[0].action_space.n)
        # the streams of FlatDQNCatch(seed=s): the same networks and generators
        streams = [SeedStreams(s, FlatDQNCatch.STREAMS) for s in self.seeds]
        init = [st.int_seed(f"{FLAT}/init") for st in streams]
        networks = [seeded(lambda: PaperQNetwork(shape, actions), i) for i in init]
        replay = [st.generator(f"{FLAT}/replay") for st in streams]
        self.agent = StackedDQNAgent(networks, actions, shape, self.config, replay, seed_chunk=seed_chunk)
        self.explore_rngs = [st.generator(f"{FLAT}/explore") for st in streams]
        self._act_rngs = [st.generator("act") for st in streams]
        self.eval_seed_bases = [default_eval_seed_base(s) for s in self.seeds]
        self.eval_phase = 0
        first = [env.reset(seed=st.int_seed("env"))[0] for env, st in zip(self.envs, streams, strict=True)]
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
        steps = check_int("steps", steps, minimum=1)
        phase = self.eval_phase
        self.eval_phase += 1
        results = []
        for i, base in enumerate(self.eval_seed_bases):
            env_seed = evaluation_seed(base, phase)
            rng = evaluation_generator(env_seed)  # as FlatDQNCatch's evaluation
            policy = lambda obs, i=i, rng=rng: self.agent.act_seed(i, obs, self.eval_epsilon, rng)  # noqa: E731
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
        """Write everything needed to continue exactly (one checkpoint file, written atomically)."""
        state = {
            "kwargs": {
                **self._kwargs,
                "config": plain_config(self._kwargs["config"]),
                **dataclasses.asdict(self.catch),
            },
            "env_steps": self.env_steps,
            "eval_phase": self.eval_phase,
            "agent": self.agent.state_dict(),
            "explore_rngs": [rng.bit_generator.state for rng in self.explore_rngs],
            "act_rngs": [rng.bit_generator.state for rng in self._act_rngs],
            "envs": [env.state_dict() for env in self.envs],
            "obs": self._obs,
        }
        save_checkpoint(path, self.name, state)

    @classmethod
    def load(cls, path: str | Path, device: str | None = None) -> FlatDQNCatchSeeds:
        """Rebuild a learner written by :meth:`save` (optionally on another ``device``).

        Raises:
            CheckpointError: the file is missing, truncated, corrupted or another learner's.
        """
        state: dict[str, Any] = load_checkpoint(path, cls.name)
        try:
            kwargs = dict(state["kwargs"])
            kwargs["config"] = None if kwargs["config"] is None else DQNConfig(**kwargs["config"])
            if device is not None:
                kwargs["device"] = device
            learner = cls(**kwargs)
            learner.env_steps, learner.eval_phase = int(state["env_steps"]), int(state["eval_phase"])
            learner.agent.load_state_dict(state["agent"])
            for rng, rng_state in zip(learner.explore_rngs, state["explore_rngs"], strict=True):
                rng.bit_generator.state = rng_state
            for rng, rng_state in zip(learner._act_rngs, state["act_rngs"], strict=True):
                rng.bit_generator.state = rng_state
            for env, env_state in zip(learner.envs, state["envs"], strict=True):
                env.load_state_dict(env_state)
            obs = np.asarray(state["obs"])
            if obs.shape != learner._obs.shape or obs.dtype != learner._obs.dtype:
                raise ValueError(f"observations {obs.dtype}{list(obs.shape)}, expected {learner._obs.dtype}")
            learner._obs = obs
        except (KeyError, TypeError, ValueError, RuntimeError) as error:  # RuntimeError: torch's shape checks
            raise CheckpointError(
                f"{path}: not a valid {cls.name} checkpoint ({type(error).__name__}: {error})"
            ) from None
        return learner


def seed_weights(learner: FlatDQNCatchSeeds, index: int) -> list[torch.Tensor]:
    """Seed ``index`` 's online weights, in ``PaperQNetwork.state_dict()`` order (copies)."""
    return [t.detach().clone() for t in learner.networks[index].state_dict().values()]
