"""DQN learners on Catch: the paper's SoC model and the flat DQN baseline, on one code path.

Both learners are :class:`baselines.common.learner.Learner` s built on the same
:class:`baselines.dqn.agent.DQNAgent` (network, replay, RMSprop, update); they differ only in
which observations, rewards and discounts they hand it.

- :class:`SoCDQNCatch` (``soc_dqn``) drives ``catch_v0.parallel_env`` and trains two DQN
  agents in parallel, each on exactly the env's local observation and reward:

  - ``high_0`` (:class:`~baselines.dqn.networks.PaperQNetwork` on the screen; actions are the
    messages) is an SMDP agent: it acts only at its decision steps (every ``asi`` steps)
    and stores one transition per decision interval, with the env's ``interval_reward``
    (the interval's ``high_gamma``-discounted reward) and the bootstrap discount
    ``high_gamma**interval_length`` (0 when the episode terminated).
  - ``low_0`` (:class:`~baselines.dqn.networks.LowAgentNetwork` on the box and the one-hot
    message) stores one transition per step with its local reward (flat reward plus
    ``comm_reward``) and discount ``low_gamma`` (0.65).

  Each agent has its own replay buffer, target network, optimizer, exploration stream and
  epsilon schedule, counted in its own transitions (the high agent's clock is its decisions).
  The discounts are the env's ``metadata["discounts"]``.
- :class:`FlatDQNCatch` (``flat_dqn``) drives the flat Gymnasium view (the screen, the flat
  reward) with one agent on :class:`~baselines.dqn.networks.PaperQNetwork` and ``config.gamma``.

**Evaluation** plays ``steps`` steps with epsilon 0.05 (:data:`EVAL_EPSILON`: the paper's
table gives no evaluation epsilon; 0.05 is our choice, DQN's) on an evaluation env of its
own, reset with seed ``eval_seed_base + phase`` for the ``phase``-th evaluation, and an
exploration generator seeded from the same pair; so evaluating never touches a training
stream and an evaluation is a pure function of the weights and the phase. SoC's
``EvalResult.extra["comm_prob"]`` is the fraction of evaluation steps whose current message
(the one the low agent sees next) is not silent: 1.0 without ``comm_penalty``.

**Seeding.** Every stream is derived from ``seed`` with ``np.random.SeedSequence([seed,
agent, stream])``: the training env's reset seed, the evaluation seed base, and per agent an
exploration generator, a replay-sampling generator and the torch seed of its network's
initialisation. Torch draws random numbers only there, under ``torch.random.fork_rng`` and
``torch.manual_seed``, so building a learner never moves torch's global generator and
there is no torch generator state to save afterwards.

**Checkpoints.** :meth:`save` writes one pickle (temp file, then ``os.replace``) holding the
constructor arguments, every agent's networks, optimizer state, replay buffer and counters,
every numpy generator state, the training env (pickled whole: its core state and its random
streams), the loop's pending state and the evaluation phase. Training after :meth:`load`
equals uninterrupted training bit for bit on the CPU. Load only files you trust (pickle).

Use ``torch.set_num_threads(1)`` on small CPUs: two threads are no faster for these
networks (``docs/learners_dqn.md``).
"""

from __future__ import annotations

import dataclasses
import math
import pickle
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from baselines.common.atomic import atomic_writer
from baselines.common.evaluation import evaluate_flat
from baselines.common.learner import EvalResult, Learner
from baselines.common.training_schedule import PARALLEL, make_schedule
from baselines.dqn.agent import DQNAgent, DQNConfig, Transition
from baselines.dqn.networks import LowAgentNetwork, PaperQNetwork
from soc_envs import catch_v0
from soc_envs.core.catch import SILENT
from soc_envs.envs.flat import CatchFlatEnv

EVAL_EPSILON = 0.05
"""Exploration of the evaluation policy (not in the paper's table; DQN's 0.05)."""
HIGH, LOW = "high_0", "low_0"
_FORMAT = "baselines.dqn.catch/1"
# SeedSequence([seed, agent, stream]): agent 0 is the learner itself (env, evaluation)
_ENV, _EVAL, _EXPLORE, _REPLAY, _INIT, _ACT = range(6)


def _seed_sequence(seed: int, agent: int, stream: int) -> np.random.SeedSequence:
    return np.random.SeedSequence([seed, agent, stream])


def _int_seed(seed: int, agent: int, stream: int) -> int:
    return int(_seed_sequence(seed, agent, stream).generate_state(1)[0])


def _generator(seed: int, agent: int, stream: int) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(_seed_sequence(seed, agent, stream)))


def _seeded(build: Callable[[], nn.Module], seed: int) -> nn.Module:
    """``build()`` with torch's CPU generator seeded by ``seed``, leaving the global generator as it was."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return build()


class _CatchDQNLearner(Learner):
    """What both Catch DQN learners share: agents, streams, evaluation bookkeeping, checkpoints.

    Subclasses build ``self.agents`` (name -> :class:`DQNAgent`) and the envs, and keep the
    constructor arguments in ``self._kwargs`` (to rebuild themselves in :meth:`load`).
    """

    def __init__(self, seed: int) -> None:
        super().__init__(seed)
        self.agents: dict[str, DQNAgent] = {}
        self.explore_rngs: dict[str, np.random.Generator] = {}
        self.eval_seed_base = _int_seed(self.seed, 0, _EVAL) % 2**31  # + phase stays a valid seed
        self.eval_phase = 0
        self._act_rng = _generator(self.seed, 0, _ACT)  # act(explore=True) only
        self._kwargs: dict[str, Any] = {}

    def _add_agent(
        self,
        name: str,
        index: int,
        build: Callable[[], nn.Module],
        num_actions: int,
        obs_shape: tuple[int, ...],
        config: DQNConfig,
    ) -> DQNAgent:
        network = _seeded(build, _int_seed(self.seed, index, _INIT))
        agent = DQNAgent(network, num_actions, obs_shape, config, _generator(self.seed, index, _REPLAY))
        self.agents[name] = agent
        self.explore_rngs[name] = _generator(self.seed, index, _EXPLORE)
        return agent

    def _next_eval_streams(self) -> tuple[int, np.random.Generator]:
        """(env seed, exploration generator) of the next evaluation phase."""
        env_seed = self.eval_seed_base + self.eval_phase
        self.eval_phase += 1
        return env_seed, np.random.default_rng([env_seed, 1])  # not the env's own SeedSequence(env_seed)

    # -- checkpoints -------------------------------------------------------------------------
    def _loop_state(self) -> dict[str, Any]:
        raise NotImplementedError

    def _set_loop_state(self, state: dict[str, Any]) -> None:
        raise NotImplementedError

    def save(self, path: str | Path) -> None:
        """Write everything needed to continue training exactly (atomically: temp file + ``os.replace``)."""
        checkpoint = {
            "format": _FORMAT,
            "learner": self.name,
            "kwargs": self._kwargs,
            "env_steps": self.env_steps,
            "eval_phase": self.eval_phase,
            "agents": {name: agent.state_dict() for name, agent in self.agents.items()},
            "explore_rngs": {name: rng.bit_generator.state for name, rng in self.explore_rngs.items()},
            "act_rng": self._act_rng.bit_generator.state,
            "loop": self._loop_state(),
        }
        with atomic_writer(path, "wb") as handle:
            pickle.dump(checkpoint, handle, protocol=pickle.HIGHEST_PROTOCOL)

    @classmethod
    def load(cls, path: str | Path, device: str | None = None) -> _CatchDQNLearner:
        """Rebuild a learner written by :meth:`save` (optionally on another ``device``)."""
        with open(path, "rb") as f:
            checkpoint = pickle.load(f)  # noqa: S301 - our own checkpoint format
        if checkpoint.get("format") != _FORMAT or checkpoint.get("learner") != cls.name:
            raise ValueError(f"{path} is not a {cls.name} checkpoint ({checkpoint.get('learner')!r})")
        kwargs = dict(checkpoint["kwargs"])
        if device is not None:
            kwargs["device"] = device
        learner = cls(**kwargs)
        learner.env_steps = checkpoint["env_steps"]
        learner.eval_phase = checkpoint["eval_phase"]
        for name, agent in learner.agents.items():
            agent.load_state_dict(checkpoint["agents"][name])
            learner.explore_rngs[name].bit_generator.state = checkpoint["explore_rngs"][name]
        learner._act_rng.bit_generator.state = checkpoint["act_rng"]
        learner._set_loop_state(checkpoint["loop"])
        return learner


def _with_device(config: DQNConfig | None, device: str | None) -> DQNConfig:
    config = DQNConfig() if config is None else config
    return config if device is None else dataclasses.replace(config, device=device)


class SoCDQNCatch(_CatchDQNLearner):
    """The paper's SoC model on Catch: a high (SMDP, messages) and a low (paddle) DQN agent.

    Args:
        size: N, the screen side.
        asi: the high agent's action-selection interval, in steps.
        comm_reward: the low agent's bonus for following the message.
        comm_penalty: None, or the high agent's cost per non-silent message (adds the
            silent message; the paper's experiment uses ``asi=1``).
        bbox: side of the low agent's box (None: the paper's 15).
        high_gamma: the high agent's discount (env ``metadata["discounts"]["high_0"]``).
        low_gamma: the low agent's discount (``metadata["discounts"]["low_0"]``).
        seed: the root of every random stream.
        config: DQN hyper-parameters of the high agent (and of the low agent when
            ``low_config`` is None); its ``gamma`` is not used (the env's discounts are).
        low_config: the low agent's, if different.
        device: overrides the configs' ``device``.
        schedule: ``"parallel"`` (the paper's: both agents learn at every step; warns,
            since the SoC model is a cyclic dependency graph with no convergence guarantee,
            though the paper finds it works in practice) or ``"coordinate_descent"`` (one
            agent learns, high first, while the other only acts, for ``phase_steps`` env
            steps, then the other; :mod:`baselines.common.training_schedule`). A frozen agent
            stores no transitions, so its replay memory, clock and epsilon stand still.
        phase_steps, rounds: of coordinate descent (see
            :func:`baselines.common.training_schedule.make_schedule`).
    """

    name = "soc_dqn"

    def __init__(
        self,
        size: int = 24,
        asi: int = 2,
        comm_reward: float = 0.1,
        comm_penalty: float | None = None,
        bbox: int | None = None,
        high_gamma: float = 0.99,
        low_gamma: float = 0.65,
        seed: int = 0,
        config: DQNConfig | None = None,
        low_config: DQNConfig | None = None,
        device: str | None = None,
        schedule: str = PARALLEL,
        phase_steps: int = 10_000,
        rounds: int | None = None,
    ) -> None:
        super().__init__(seed)
        env_kwargs = dict(
            size=size,
            asi=asi,
            comm_reward=comm_reward,
            comm_penalty=comm_penalty,
            bbox=bbox,
            high_gamma=high_gamma,
            low_gamma=low_gamma,
        )
        self._kwargs = {
            **env_kwargs,
            "seed": seed,
            "config": config,
            "low_config": low_config,
            "device": device,
            "schedule": schedule,
            "phase_steps": phase_steps,
            "rounds": rounds,
        }
        self.env = catch_v0.parallel_env(**env_kwargs)
        self.eval_env = catch_v0.parallel_env(**env_kwargs)
        self.schedule = make_schedule(schedule, self.env.dependency_graph(), None, phase_steps, rounds)
        discounts = self.env.metadata["discounts"]
        self.high_gamma, self.low_gamma = float(discounts[HIGH]), float(discounts[LOW])
        high_config = _with_device(config, device)
        low_config = _with_device(low_config if low_config is not None else config, device)
        screen = self.env.observation_space(HIGH).shape
        box = self.env.observation_space(LOW).shape
        messages = int(self.env.action_space(HIGH).n)
        flat_actions = int(self.env.action_space(LOW).n)
        cfg = self.env.config
        self.high = self._add_agent(HIGH, 1, lambda: PaperQNetwork(screen, messages), messages, screen, high_config)
        self.low = self._add_agent(
            LOW, 2, lambda: LowAgentNetwork(cfg.bbox, messages, flat_actions), flat_actions, box, low_config
        )
        self._obs, infos = self.env.reset(seed=_int_seed(self.seed, 0, _ENV))
        self._decision = bool(infos[HIGH]["decision_step"])
        self._message = cfg.initial_message
        """The high agent's current message, submitted (and ignored) between its decisions."""
        self._interval_obs: np.ndarray | None = None
        """The screen the current message was chosen on (the pending SMDP transition's obs)."""

    def train(self, steps: int) -> None:
        """Run ``steps`` env steps; both agents act, store their transitions and learn."""
        env, high, low = self.env, self.high, self.low
        high_rng, low_rng = self.explore_rngs[HIGH], self.explore_rngs[LOW]
        for step in range(self.env_steps, self.env_steps + steps):
            learning = self.schedule.learners(step)
            obs = self._obs
            if self._decision:
                self._message = int(high.act(obs[HIGH][None], high.training_epsilon(), high_rng)[0])
                self._interval_obs = obs[HIGH]
            action = int(low.act(obs[LOW][None], low.training_epsilon(), low_rng)[0])
            next_obs, rewards, terminations, _, infos = env.step({HIGH: self._message, LOW: action})
            terminated = terminations[LOW]
            low_discount = 0.0 if terminated else self.low_gamma
            if LOW in learning:
                low.observe(Transition(obs[LOW], action, rewards[LOW], low_discount, next_obs[LOW]))
            info = infos[HIGH]
            if info["interval_end"] and HIGH in learning:
                high_discount = 0.0 if terminated else self.high_gamma ** info["interval_length"]
                reward = info["interval_reward"]
                high.observe(Transition(self._interval_obs, self._message, reward, high_discount, next_obs[HIGH]))
            if env.agents:
                self._obs, self._decision = next_obs, info["decision_step"]
            else:
                self._obs, infos = env.reset()
                self._decision = infos[HIGH]["decision_step"]
        self.env_steps += steps

    def _policy(self, observations: dict, epsilon: float, rng: np.random.Generator) -> dict[str, int]:
        return {
            HIGH: int(self.high.act(observations[HIGH][None], epsilon, rng)[0]),
            LOW: int(self.low.act(observations[LOW][None], epsilon, rng)[0]),
        }

    def act(self, observation: dict, explore: bool = False) -> dict[str, int]:
        """Both agents' actions for a ``catch_v0`` observations dict.

        Greedy, or with each agent's current training epsilon when ``explore`` (drawn from
        a stream of its own). The env uses the high agent's action only at its decision steps.
        """
        if not explore:
            return {
                HIGH: int(self.high.greedy(observation[HIGH][None])[0]),
                LOW: int(self.low.greedy(observation[LOW][None])[0]),
            }
        return {
            HIGH: int(self.high.act(observation[HIGH][None], self.high.training_epsilon(), self._act_rng)[0]),
            LOW: int(self.low.act(observation[LOW][None], self.low.training_epsilon(), self._act_rng)[0]),
        }

    def evaluate(self, steps: int) -> EvalResult:
        """Play ``steps`` steps with epsilon 0.05 on the evaluation env (see the module docs).

        The protocol of :func:`baselines.common.evaluation.evaluate_parallel` (only completed
        episodes count), plus ``extra["comm_prob"]``; the high agent is asked only at its
        decision steps.
        """
        seed, rng = self._next_eval_streams()
        env = self.eval_env
        obs, infos = env.reset(seed=seed)
        decision, message = infos[HIGH]["decision_step"], env.config.initial_message
        scores: list[float] = []
        lengths: list[int] = []
        score, length, speaking = 0.0, 0, 0
        for _ in range(steps):
            if decision:
                message = int(self.high.act(obs[HIGH][None], EVAL_EPSILON, rng)[0])
            action = int(self.low.act(obs[LOW][None], EVAL_EPSILON, rng)[0])
            obs, _, _, _, infos = env.step({HIGH: message, LOW: action})
            speaking += infos[LOW]["message"] != SILENT
            score += infos[LOW]["flat_reward"]
            length += 1
            decision = infos[HIGH]["decision_step"]
            if not env.agents:
                scores.append(score)
                lengths.append(length)
                score, length = 0.0, 0
                obs, infos = env.reset()
                decision = infos[HIGH]["decision_step"]
        return EvalResult(
            score=float(np.mean(scores)) if scores else math.nan,
            steps_per_episode=float(np.mean(lengths)) if lengths else math.nan,
            episodes=len(scores),
            extra={"comm_prob": speaking / steps if steps else math.nan},
        )

    def _loop_state(self) -> dict[str, Any]:
        return {
            "env": self.env,
            "obs": self._obs,
            "decision": self._decision,
            "message": self._message,
            "interval_obs": self._interval_obs,
        }

    def _set_loop_state(self, state: dict[str, Any]) -> None:
        self.env = state["env"]
        self._obs, self._decision = state["obs"], state["decision"]
        self._message, self._interval_obs = state["message"], state["interval_obs"]


class FlatDQNCatch(_CatchDQNLearner):
    """Flat DQN on Catch: one agent on the whole screen with the flat reward.

    Args:
        size: N, the screen side.
        seed: the root of every random stream.
        config: DQN hyper-parameters (``gamma`` is the agent's discount).
        device: overrides ``config.device``.
    """

    name = "flat_dqn"

    def __init__(
        self, size: int = 24, seed: int = 0, config: DQNConfig | None = None, device: str | None = None
    ) -> None:
        super().__init__(seed)
        self._kwargs = {"size": size, "seed": seed, "config": config, "device": device}
        self.env = CatchFlatEnv(size=size)
        self.eval_env = CatchFlatEnv(size=size)
        self.config = _with_device(config, device)
        shape = self.env.observation_space.shape
        actions = int(self.env.action_space.n)
        self.agent = self._add_agent("flat", 1, lambda: PaperQNetwork(shape, actions), actions, shape, self.config)
        self._obs, _ = self.env.reset(seed=_int_seed(self.seed, 0, _ENV))

    def train(self, steps: int) -> None:
        """Run ``steps`` env steps, storing each transition and learning as it goes."""
        env, agent, rng, gamma = self.env, self.agent, self.explore_rngs["flat"], self.config.gamma
        for _ in range(steps):
            obs = self._obs
            action = int(agent.act(obs[None], agent.training_epsilon(), rng)[0])
            next_obs, reward, terminated, truncated, _ = env.step(action)
            agent.observe(Transition(obs, action, reward, 0.0 if terminated else gamma, next_obs))
            self._obs = env.reset()[0] if terminated or truncated else next_obs
        self.env_steps += steps

    def act(self, observation: np.ndarray, explore: bool = False) -> int:
        """The action for a flat observation ``uint8[1, N, N]``.

        Greedy, or with the current training epsilon when ``explore`` (drawn from a stream
        of its own).
        """
        if not explore:
            return int(self.agent.greedy(observation[None])[0])
        return int(self.agent.act(observation[None], self.agent.training_epsilon(), self._act_rng)[0])

    def evaluate(self, steps: int) -> EvalResult:
        """Play ``steps`` steps with epsilon 0.05 on the evaluation env (see the module docs)."""
        seed, rng = self._next_eval_streams()
        return evaluate_flat(
            self.eval_env, lambda obs: int(self.agent.act(obs[None], EVAL_EPSILON, rng)[0]), steps, seed
        )

    def _loop_state(self) -> dict[str, Any]:
        return {"env": self.env, "obs": self._obs}

    def _set_loop_state(self, state: dict[str, Any]) -> None:
        self.env, self._obs = state["env"], state["obs"]
