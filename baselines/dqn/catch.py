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
  epsilon schedule. The low agent's clock is its transitions (env steps). With
  ``high_clock="env_steps"`` (the default; ``"decisions"``, one tick per decision, is the
  other reading, ``docs/protocol.md`` section 5) the high agent's clock counts env steps too: each
  interval's transition advances it by the interval's length (``interval_length``, shorter
  than ``asi`` when the episode ends inside it; ``DQNAgent.observe(..., ticks=...)``), so its
  learning starts, learning frequency, target sync and epsilon schedule are in env steps,
  while its replay buffer still holds one transition per interval.
  The discounts are the env's ``metadata["discounts"]``.
- :class:`FlatDQNCatch` (``flat_dqn``) drives the flat Gymnasium view (the screen, the flat
  reward) with one agent on :class:`~baselines.dqn.networks.PaperQNetwork` and ``config.gamma``.

**Catch parameters** are the fields of :class:`soc_envs.core.catch.CatchConfig` (``size``,
``asi``, ``comm_reward``, ``comm_penalty``, ``bbox``, ``high_gamma``, ``low_gamma``,
``max_steps``), taken as keywords (``SoCDQNCatch(seed=0, size=24, comm_reward=0.1)``) and
turned into one ``CatchConfig`` (``learner.catch``) that both the training and the
evaluation env are built from; an unknown keyword raises ``TypeError``. The flat learner's
screen uses ``size`` and ``max_steps`` only.

**Evaluation** plays ``steps`` steps with epsilon ``eval_epsilon`` (default
:data:`baselines.common.evaluation.EVAL_EPSILON`, greedy: the paper gives no evaluation
epsilon, the authors' group's code evaluates greedily; ``docs/protocol.md``) through
:func:`baselines.common.evaluation.evaluate_parallel` (SoC) or ``evaluate_flat`` (flat), on
an evaluation env of its own reset with :func:`~baselines.common.seeding.evaluation_seed`
for the ``phase``-th evaluation (base :func:`~baselines.common.seeding.default_eval_seed_base`,
``1_000_000 * (seed + 1)``, the same for every learner of the suite), with the exploration
generator :func:`~baselines.common.seeding.evaluation_generator` of that env seed; so
evaluating never touches a training stream and an evaluation is a pure function of the
weights and the phase. SoC's ``EvalResult.extra["comm_prob"]`` is the fraction of evaluation
steps whose current message (the one the low agent sees next) is not silent: 1.0 without
``comm_penalty``.

**Seeding** (:class:`baselines.common.seeding.SeedStreams`): every stream is a named child
of ``SeedSequence(seed)``, the names in the class's ``STREAMS``: ``env`` (the training env's
reset seed), ``act`` (:meth:`act` with ``explore``), and per agent ``<agent>/init`` (the torch
seed of its network's initialisation), ``<agent>/explore`` (its training epsilon-greedy
draws) and ``<agent>/replay`` (its minibatches); the agents are ``high_0`` and ``low_0``
(SoC) or ``flat``. Torch draws random numbers only at initialisation, under
``torch.random.fork_rng`` and ``torch.manual_seed``, so building a learner never moves
torch's global generator and there is no torch generator state to save afterwards.

**Checkpoints** (:meth:`save`, :func:`baselines.common.checkpoint.save_checkpoint`: JSON and
``.npy`` arrays in a zip, written atomically; loading runs no code from the file) hold the
constructor arguments (the Catch config and the DQN configs as plain fields), every agent's
networks, optimizer state, replay buffer and counters, every generator state, the training
env's :meth:`~soc_envs.envs.base.SoCParallelEnv.state_dict`, the loop's pending state and
the evaluation phase. Training after :meth:`load` equals uninterrupted training bit for bit
on the CPU. A missing, truncated or corrupted file, or another learner's checkpoint, raises
:class:`~baselines.common.checkpoint.CheckpointError`.

Use ``torch.set_num_threads(1)`` on small CPUs: two threads are no faster for these
networks (``docs/learners_dqn.md``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from baselines.common.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from baselines.common.checks import check_epsilon
from baselines.common.evaluation import EVAL_EPSILON, evaluate_flat, evaluate_parallel
from baselines.common.learner import EvalResult, Learner
from baselines.common.seeding import SeedStreams, default_eval_seed_base, evaluation_generator, evaluation_seed
from baselines.common.training_schedule import PARALLEL, make_schedule
from baselines.dqn.agent import DQNAgent, DQNConfig, Transition, as_dqn_config
from baselines.dqn.networks import LowAgentNetwork, PaperQNetwork
from soc_envs import catch_v0
from soc_envs.core._validate import check_int
from soc_envs.core.catch import SILENT, CatchConfig
from soc_envs.envs.catch import NO_ACTION, catch_config
from soc_envs.envs.flat import CatchFlatEnv

HIGH, LOW, FLAT = "high_0", "low_0", "flat"
HIGH_CLOCKS = ("decisions", "env_steps")
"""The values of :class:`SoCDQNCatch`'s ``high_clock``: what the high agent's clock counts."""


def agent_streams(*agents: str) -> tuple[str, ...]:
    """The learner's streams ``env`` and ``act``, then ``<agent>/init``, ``/explore``, ``/replay`` per agent."""
    return ("env", "act", *(f"{agent}/{part}" for agent in agents for part in ("init", "explore", "replay")))


def seeded(build: Callable[[], nn.Module], seed: int) -> nn.Module:
    """``build()`` with torch's CPU generator seeded by ``seed``, leaving the global generator as it was."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return build()


def dqn_config(config: DQNConfig | None, device: str | None) -> DQNConfig:
    """``config`` (default: the paper's Catch column) on ``device`` if given."""
    config = DQNConfig() if config is None else config
    return config if device is None else dataclasses.replace(config, device=device)


def plain_config(config: DQNConfig | None) -> dict[str, Any] | None:
    """A DQNConfig as its fields (None stays None): what a checkpoint stores."""
    return None if config is None else dataclasses.asdict(config)


class _CatchDQNLearner(Learner):
    """What both Catch DQN learners share: the Catch config, streams, agents, evaluation, checkpoints.

    Subclasses declare ``STREAMS``, build ``self.agents`` (name -> :class:`DQNAgent`) with
    :meth:`_add_agent` and the envs from ``self.catch``, and keep their other constructor
    arguments, as plain data, in ``self._kwargs`` (to rebuild themselves in :meth:`load`).
    """

    STREAMS: tuple[str, ...] = ()
    _CONFIGS: tuple[str, ...] = ("config",)
    """Constructor arguments that are DQNConfigs (stored as their fields)."""

    def __init__(self, seed: int, catch: dict[str, Any], eval_epsilon: float = EVAL_EPSILON) -> None:
        super().__init__(seed)
        self.eval_epsilon = check_epsilon("eval_epsilon", eval_epsilon)
        """Exploration of the evaluation policy (0: greedy)."""
        self.streams = SeedStreams(self.seed, self.STREAMS)
        self.catch: CatchConfig = catch_config(**catch)
        """The one Catch config of the training and the evaluation env."""
        self.agents: dict[str, DQNAgent] = {}
        self.explore_rngs: dict[str, np.random.Generator] = {}
        self.eval_seed_base = default_eval_seed_base(self.seed)
        self.eval_phase = 0
        self._act_rng = self.streams.generator("act")  # act(explore=True) only
        self._kwargs: dict[str, Any] = {"seed": self.seed, "eval_epsilon": self.eval_epsilon}

    def _add_agent(
        self, name: str, build: Callable[[], nn.Module], num_actions: int, obs_shape: tuple[int, ...], config: DQNConfig
    ) -> DQNAgent:
        network = seeded(build, self.streams.int_seed(f"{name}/init"))
        agent = DQNAgent(network, num_actions, obs_shape, config, self.streams.generator(f"{name}/replay"))
        self.agents[name] = agent
        self.explore_rngs[name] = self.streams.generator(f"{name}/explore")
        return agent

    def _next_eval_streams(self) -> tuple[int, np.random.Generator]:
        """(env seed, exploration generator) of the next evaluation phase."""
        env_seed = evaluation_seed(self.eval_seed_base, self.eval_phase)
        self.eval_phase += 1
        return env_seed, evaluation_generator(env_seed)

    # -- checkpoints -------------------------------------------------------------------------
    def _loop_state(self) -> dict[str, Any]:
        raise NotImplementedError

    def _set_loop_state(self, state: dict[str, Any]) -> None:
        raise NotImplementedError

    def save(self, path: str | Path) -> None:
        """Write everything needed to continue training exactly (one checkpoint file, written atomically)."""
        kwargs = {**self._kwargs, **{k: plain_config(self._kwargs[k]) for k in self._CONFIGS}}
        state = {
            "kwargs": {**kwargs, **dataclasses.asdict(self.catch)},
            "env_steps": self.env_steps,
            "eval_phase": self.eval_phase,
            "agents": {name: agent.state_dict() for name, agent in self.agents.items()},
            "explore_rngs": {name: rng.bit_generator.state for name, rng in self.explore_rngs.items()},
            "act_rng": self._act_rng.bit_generator.state,
            "loop": self._loop_state(),
        }
        save_checkpoint(path, self.name, state)

    @classmethod
    def load(cls, path: str | Path, device: str | None = None) -> _CatchDQNLearner:
        """Rebuild a learner written by :meth:`save` (optionally on another ``device``).

        Raises:
            CheckpointError: the file is missing, truncated, corrupted or another learner's.
        """
        state = load_checkpoint(path, cls.name)
        try:
            kwargs = dict(state["kwargs"])
            for key in cls._CONFIGS:
                kwargs[key] = None if kwargs[key] is None else DQNConfig(**kwargs[key])
            if cls is SoCDQNCatch:  # written before high_clock existed: the clock of that code
                kwargs.setdefault("high_clock", "decisions")
            if device is not None:
                kwargs["device"] = device
            learner = cls(**kwargs)
            learner.env_steps, learner.eval_phase = int(state["env_steps"]), int(state["eval_phase"])
            for name, agent in learner.agents.items():
                agent.load_state_dict(state["agents"][name])
                learner.explore_rngs[name].bit_generator.state = state["explore_rngs"][name]
            learner._act_rng.bit_generator.state = state["act_rng"]
            learner._set_loop_state(state["loop"])
        except (KeyError, TypeError, ValueError, RuntimeError) as error:  # RuntimeError: torch's shape checks
            raise CheckpointError(
                f"{path}: not a valid {cls.name} checkpoint ({type(error).__name__}: {error})"
            ) from None
        return learner


class SoCDQNCatch(_CatchDQNLearner):
    """The paper's SoC model on Catch: a high (SMDP, messages) and a low (paddle) DQN agent.

    Args:
        seed: the root of every random stream (:data:`STREAMS`).
        config: DQN hyper-parameters of the high agent (and of the low agent when
            ``low_config`` is None); its ``gamma`` is not used (the env's discounts are).
            A dict of :class:`~baselines.dqn.agent.DQNConfig` fields is accepted too (what
            an experiment's JSON kwargs hold), e.g. ``{"momentum": 0.0, "rms_eps": 1e-7}``.
        low_config: the low agent's, if different.
        device: overrides the configs' ``device``.
        eval_epsilon: exploration of the evaluation policy (default greedy).
        schedule: ``"parallel"`` (the paper's: both agents learn at every step; warns,
            since the SoC model is a cyclic dependency graph with no convergence guarantee,
            though the paper finds it works in practice) or ``"coordinate_descent"`` (one
            agent learns, high first, while the other only acts, for ``phase_steps`` env
            steps, then the other; :mod:`baselines.common.training_schedule`). A frozen agent
            stores no transitions, so its replay memory, clock and epsilon stand still.
        phase_steps, rounds: of coordinate descent (see
            :func:`baselines.common.training_schedule.make_schedule`).
        high_clock: what the high agent's clock (its ``learning_starts``, ``train_freq``,
            ``target_update`` and epsilon schedule) counts: ``"env_steps"`` (the default since
            the protocol decision, ``docs/protocol.md`` section 5: each interval's transition
            counts its length in env steps, ``info["interval_length"]``, shorter than ``asi``
            when the episode ends inside it; see :meth:`DQNAgent.observe`) or
            ``"decisions"`` (one tick per decision interval, the reading of sessions 1-5).
            Either way the high agent stores one transition per interval. Checkpoints written
            before the option existed load as ``"decisions"``.
        **catch: the Catch parameters, fields of :class:`~soc_envs.core.catch.CatchConfig`
            (``size``, ``asi``, ``comm_reward``, ``comm_penalty``, ...; not given: its
            defaults, the paper's). ``high_gamma`` and ``low_gamma`` are the agents'
            discounts (the env's ``metadata["discounts"]``).
    """

    name = "soc_dqn"
    STREAMS = agent_streams(HIGH, LOW)
    _CONFIGS = ("config", "low_config")

    def __init__(
        self,
        seed: int = 0,
        config: DQNConfig | dict[str, Any] | None = None,
        low_config: DQNConfig | dict[str, Any] | None = None,
        device: str | None = None,
        schedule: str = PARALLEL,
        phase_steps: int = 10_000,
        rounds: int | None = None,
        eval_epsilon: float = EVAL_EPSILON,
        high_clock: str = "env_steps",
        **catch: Any,
    ) -> None:
        if not isinstance(high_clock, str) or high_clock not in HIGH_CLOCKS:
            raise ValueError(f"high_clock must be one of {HIGH_CLOCKS}, got {high_clock!r}")
        super().__init__(seed, catch, eval_epsilon)
        config, low_config = as_dqn_config(config), as_dqn_config(low_config)
        self._kwargs.update(
            config=config,
            low_config=low_config,
            device=device,
            schedule=schedule,
            phase_steps=phase_steps,
            rounds=rounds,
            high_clock=high_clock,
        )
        self.high_clock = high_clock
        """What the high agent's clock counts: ``"decisions"`` or ``"env_steps"``."""
        self.env = catch_v0.parallel_env(config=self.catch)
        self.eval_env = catch_v0.parallel_env(config=self.catch)
        self.schedule = make_schedule(schedule, self.env.dependency_graph(), None, phase_steps, rounds)
        discounts = self.env.metadata["discounts"]
        self.high_gamma, self.low_gamma = float(discounts[HIGH]), float(discounts[LOW])
        high_config = dqn_config(config, device)
        low_config = dqn_config(low_config if low_config is not None else config, device)
        screen = self.env.observation_space(HIGH).shape
        box = self.env.observation_space(LOW).shape
        messages = int(self.env.action_space(HIGH).n)
        flat_actions = int(self.env.action_space(LOW).n)
        bbox = self.catch.bbox
        self.high = self._add_agent(HIGH, lambda: PaperQNetwork(screen, messages), messages, screen, high_config)
        self.low = self._add_agent(
            LOW, lambda: LowAgentNetwork(bbox, messages, flat_actions), flat_actions, box, low_config
        )
        self._obs, infos = self.env.reset(seed=self.streams.int_seed("env"))
        self._decision = bool(infos[HIGH]["decision_step"])
        self._message = self.catch.initial_message
        """The high agent's current message, submitted (and ignored) between its decisions."""
        self._interval_obs: np.ndarray | None = None
        """The screen the current message was chosen on (the pending SMDP transition's obs)."""

    def train(self, steps: int) -> None:
        """Run ``steps`` env steps; both agents act, store their transitions and learn."""
        steps = check_int("steps", steps, minimum=0)
        env, high, low = self.env, self.high, self.low
        high_rng, low_rng = self.explore_rngs[HIGH], self.explore_rngs[LOW]
        env_clock = self.high_clock == "env_steps"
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
                length = info["interval_length"]
                high_discount = 0.0 if terminated else self.high_gamma**length
                transition = Transition(
                    self._interval_obs, self._message, info["interval_reward"], high_discount, next_obs[HIGH]
                )
                high.observe(transition, int(length) if env_clock else 1)
            if env.agents:
                self._obs, self._decision = next_obs, info["decision_step"]
            else:
                self._obs, infos = env.reset()
                self._decision = infos[HIGH]["decision_step"]
        self.env_steps += steps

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
        """Play ``steps`` steps with epsilon ``eval_epsilon`` on the evaluation env (see the module docs).

        :func:`~baselines.common.evaluation.evaluate_parallel` (only completed episodes
        count), plus ``extra["comm_prob"]``; the high agent is asked only at its decision
        steps, which the env's infos announce.
        """
        steps = check_int("steps", steps, minimum=1)
        seed, rng = self._next_eval_streams()
        high, low = self.high, self.low
        watch = {"decision": False, "message": self.catch.initial_message, "speaking": 0}

        def on_infos(infos: dict) -> None:
            watch["decision"] = infos[HIGH]["decision_step"]
            if infos[LOW]["flat_action"] != NO_ACTION:  # a step's info, not a reset's: the message seen next
                watch["speaking"] += infos[LOW]["message"] != SILENT

        def policy(obs: dict) -> dict[str, int]:
            if watch["decision"]:
                watch["message"] = int(high.act(obs[HIGH][None], self.eval_epsilon, rng)[0])
            return {HIGH: watch["message"], LOW: int(low.act(obs[LOW][None], self.eval_epsilon, rng)[0])}

        result = evaluate_parallel(self.eval_env, policy, steps, seed, on_infos=on_infos)
        result.extra["comm_prob"] = watch["speaking"] / steps
        return result

    def _loop_state(self) -> dict[str, Any]:
        return {
            "env": self.env.state_dict(),
            "obs": dict(self._obs),
            "decision": bool(self._decision),
            "message": int(self._message),
            "interval_obs": self._interval_obs,
        }

    def _set_loop_state(self, state: dict[str, Any]) -> None:
        self.env.load_state_dict(state["env"])
        self._obs = {agent: np.asarray(state["obs"][agent]) for agent in (HIGH, LOW)}
        self._decision, self._message = bool(state["decision"]), int(state["message"])
        interval_obs = state["interval_obs"]
        self._interval_obs = None if interval_obs is None else np.asarray(interval_obs)


class FlatDQNCatch(_CatchDQNLearner):
    """Flat DQN on Catch: one agent on the whole screen with the flat reward.

    Args:
        seed: the root of every random stream (:data:`STREAMS`).
        config: DQN hyper-parameters (``gamma`` is the agent's discount), a DQNConfig or a dict
            of its fields.
        device: overrides ``config.device``.
        eval_epsilon: exploration of the evaluation policy (default greedy).
        **catch: the Catch parameters (fields of :class:`~soc_envs.core.catch.CatchConfig`);
            the flat screen uses ``size`` and ``max_steps``.
    """

    name = "flat_dqn"
    STREAMS = agent_streams(FLAT)

    def __init__(
        self,
        seed: int = 0,
        config: DQNConfig | dict[str, Any] | None = None,
        device: str | None = None,
        eval_epsilon: float = EVAL_EPSILON,
        **catch: Any,
    ) -> None:
        super().__init__(seed, catch, eval_epsilon)
        config = as_dqn_config(config)
        self._kwargs.update(config=config, device=device)
        self.env = CatchFlatEnv(config=self.catch)
        self.eval_env = CatchFlatEnv(config=self.catch)
        self.config = dqn_config(config, device)
        shape = self.env.observation_space.shape
        actions = int(self.env.action_space.n)
        self.agent = self._add_agent(FLAT, lambda: PaperQNetwork(shape, actions), actions, shape, self.config)
        self._obs, _ = self.env.reset(seed=self.streams.int_seed("env"))

    def train(self, steps: int) -> None:
        """Run ``steps`` env steps, storing each transition and learning as it goes."""
        steps = check_int("steps", steps, minimum=0)
        env, agent, rng, gamma = self.env, self.agent, self.explore_rngs[FLAT], self.config.gamma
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
        """Play ``steps`` steps with epsilon ``eval_epsilon`` on the evaluation env (see the module docs)."""
        steps = check_int("steps", steps, minimum=1)
        seed, rng = self._next_eval_streams()
        return evaluate_flat(
            self.eval_env, lambda obs: int(self.agent.act(obs[None], self.eval_epsilon, rng)[0]), steps, seed
        )

    def _loop_state(self) -> dict[str, Any]:
        return {"env": self.env.state_dict(), "obs": self._obs}

    def _set_loop_state(self, state: dict[str, Any]) -> None:
        self.env.load_state_dict(state["env"])
        self._obs = np.asarray(state["obs"])
