"""The paper's flat DQN baselines over Stable-Baselines3: DQN-clipped and DQN-scaled.

:class:`SB3DQNLearner` implements :class:`baselines.common.learner.Learner` on the flat
Gymnasium views (``soc_envs/Catch-v0``, ``soc_envs/PacBoy-v0``) with the paper's network
(:mod:`baselines.sb3.extractors`):

- ``variant="dqn_clipped"``: SB3's DQN; the *training* env's rewards are clipped to
  [-1, 1] by :class:`ClippedReward` (DQN's Atari recipe). The evaluation env is not
  wrapped, so :meth:`~SB3DQNLearner.evaluate` reports the true flat score.
- ``variant="dqn_scaled"``: :class:`baselines.sb3.popart.PopArtDQN`, no clipping.

Hyper-parameters (:class:`SB3DQNConfig`, defaults :func:`paper_config` per env) come from
the paper's table, :mod:`baselines.dqn.paper_table`; the few it lacks (SB3's gradient
clipping, Pop-Art's lower bound on sigma) are ours and marked **decided** here.
Two changes to SB3's defaults keep the paper's protocol exact under repeated
``train`` calls (the benchmark's epochs):

- SB3 anneals epsilon as a function of the progress of one ``learn`` call, which restarts
  with every call; here epsilon is a function of the total training steps
  (:class:`StepEpsilonMixin`), so epochs continue the paper's schedule.
- ``train(steps)`` requires ``steps`` to be a multiple of ``train_freq``: SB3 collects
  ``train_freq`` steps per rollout, so any other count would overshoot.

Random streams: the SB3 model gets the learner's ``seed`` itself (SB3 seeds python's,
numpy's and torch's global RNGs, the action space and the training env from that one
int, so a run is SB3's run for that seed). SB3 then draws replay minibatches and epsilon
coin flips from the *global* numpy RNG: the learner owns a private copy of the global
states and swaps it in only while it trains, so learners sharing a process do not
disturb each other (or the caller). The learner's own ``act`` stream is
:class:`~baselines.common.seeding.SeedStreams` stream ``"act"``; evaluation phase k uses
the shared :func:`~baselines.common.seeding.evaluation_seed` /
:func:`~baselines.common.seeding.evaluation_generator`.

Checkpoints (:meth:`~SB3DQNLearner.save`) are one :mod:`baselines.common.checkpoint` file
(JSON and ``.npy`` arrays, no pickle; :mod:`baselines.sb3.state` takes SB3's pieces
apart): the policy's and the optimiser's ``state_dict``, the replay buffer's arrays, the
model's counters and ``_last_obs``, the training env mid-episode (the flat env's
``state_dict``, the wrappers' counters and flags, the ``DummyVecEnv`` buffers), the action
space's generator, the global RNG states and the learner's own streams.
:meth:`~SB3DQNLearner.load` builds a fresh learner from the saved config, as the
constructor does, and puts that state back; on CPU, training after ``load`` equals
training without the interruption bit for bit (tested).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import DQN
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

import soc_envs  # noqa: F401  (registers the flat views)
from baselines.common.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from baselines.common.evaluation import EVAL_EPSILON, evaluate_flat
from baselines.common.exploration import LinearSchedule
from baselines.common.learner import EvalResult, Learner
from baselines.common.rmsprop import RMSprop
from baselines.common.seeding import SeedStreams, default_eval_seed_base, evaluation_generator, evaluation_seed
from baselines.dqn.paper_table import BY_ENV, CATCH, PAC_BOY, PaperDQNSettings
from baselines.sb3.extractors import paper_policy_kwargs
from baselines.sb3.popart import PopArtDQN
from baselines.sb3.state import (
    capture_global_rng,
    load_model_state,
    load_train_env_state,
    model_state,
    restore_global_rng,
    train_env_state,
)
from baselines.sb3.wrappers import ClippedReward, FruitCounter
from soc_envs.core._validate import check_int

VARIANTS = ("dqn_clipped", "dqn_scaled")
ENVS = ("catch", "pac_boy")
STREAMS = ("act",)
"""The learner's own random streams (:class:`~baselines.common.seeding.SeedStreams` names); SB3 seeds its own."""
CHECKPOINT_NAME = "sb3_dqn"
"""The learner name in this learner's checkpoint header (both variants; the variant is in the state)."""
_FORMAT = 2  # of the state tree inside the checkpoint (1 was the pickled zip)

# The paper's settings that SB3DQNConfig shares with baselines.dqn.paper_table (same names).
_TABLE_FIELDS = (
    "buffer_size",
    "batch_size",
    "train_freq",
    "target_update",
    "gamma",
    "learning_rate",
    "momentum",
    "rms_alpha",
    "rms_eps",
    "epsilon_initial",
    "epsilon_final",
    "epsilon_anneal_steps",
    "learning_starts",
)
# The paper gives Pop-Art's step size only in its Pac-Boy column (its Catch has no DQN-scaled).
_POPART_BETA = PAC_BOY.popart_beta


@dataclass(frozen=True)
class SB3DQNConfig:
    """Hyper-parameters of the SB3 DQN learners (defaults: the paper's Catch column).

    The paper's fields mean what :class:`baselines.dqn.paper_table.PaperDQNSettings` says
    (counts in env steps); the values live there, not here.
    """

    buffer_size: int = CATCH.buffer_size
    """Replay memory in transitions."""
    batch_size: int = CATCH.batch_size
    """Minibatch size."""
    train_freq: int = CATCH.train_freq
    """One gradient step every ``train_freq`` env steps."""
    target_update: int = CATCH.target_update
    """Target network copy every ``target_update`` env steps."""
    gamma: float = CATCH.gamma
    """Discount."""
    learning_rate: float = CATCH.learning_rate
    """RMSprop step size."""
    momentum: float = CATCH.momentum
    """RMSprop heavy-ball momentum, torch's ``momentum`` argument (0: the table's 0.95 is ``rms_alpha``)."""
    rms_alpha: float = CATCH.rms_alpha
    """RMSprop decay of the mean squared gradient."""
    rms_eps: float = CATCH.rms_eps
    """RMSprop term added to the root mean square (outside the square root, as torch does)."""
    epsilon_initial: float = CATCH.epsilon_initial
    """Training epsilon at step 0."""
    epsilon_final: float = CATCH.epsilon_final
    """Training epsilon after annealing."""
    epsilon_anneal_steps: int = CATCH.epsilon_anneal_steps
    """Env steps of the linear anneal, counted from step 0."""
    learning_starts: int = CATCH.learning_starts
    """Uniformly random actions and no gradient step before this many env steps."""
    max_grad_norm: float = 10.0
    """Gradient norm clipping (**decided**: SB3's DQN default; the loss is SB3's Huber loss)."""
    popart_beta: float = _POPART_BETA
    """DQN-scaled only: step size of the Pop-Art moment EMAs (the paper's, from its Pac-Boy
    column, for both envs)."""
    popart_sigma_min: float = 1e-4
    """DQN-scaled only: lower bound on the Pop-Art scale (**decided**, see :mod:`baselines.sb3.popart`)."""

    def __post_init__(self) -> None:
        for name in ("buffer_size", "batch_size", "train_freq", "target_update"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.learning_starts < 0:
            raise ValueError(f"learning_starts must be >= 0, got {self.learning_starts}")

    @property
    def epsilon_schedule(self) -> LinearSchedule:
        """Training epsilon as a function of the env steps taken."""
        return LinearSchedule(self.epsilon_initial, self.epsilon_final, self.epsilon_anneal_steps)


def paper_config(env: str, **overrides: Any) -> SB3DQNConfig:
    """The paper's DQN hyper-parameters for ``env`` ("catch" or "pac_boy"), with ``overrides``."""
    if env not in ENVS:
        raise ValueError(f"env must be one of {ENVS}, got {env!r}")
    column: PaperDQNSettings = BY_ENV[env]
    base = SB3DQNConfig(
        **{name: getattr(column, name) for name in _TABLE_FIELDS},
        popart_beta=_POPART_BETA if column.popart_beta is None else column.popart_beta,
    )
    return dataclasses.replace(base, **overrides)


class StepEpsilonMixin:
    """Makes a DQN's epsilon a function of its total env steps (``epsilon_schedule(num_timesteps)``)."""

    epsilon_schedule: LinearSchedule

    def _on_step(self) -> None:
        super()._on_step()  # target network update (and SB3's own schedule, overwritten here)
        self.exploration_rate = self.epsilon_schedule(self.num_timesteps)
        self.logger.record("rollout/exploration_rate", self.exploration_rate)


class ClippedDQN(StepEpsilonMixin, DQN):
    """SB3's DQN with the step-based epsilon (the model of DQN-clipped)."""


class ScaledDQN(StepEpsilonMixin, PopArtDQN):
    """Pop-Art DQN with the step-based epsilon (the model of DQN-scaled)."""


class SB3DQNLearner(Learner):
    """DQN-clipped or DQN-scaled (SB3) on flat Catch or flat Pac-Boy.

    Args:
        variant: "dqn_clipped" or "dqn_scaled" (also the learner's ``name``).
        env: "catch" or "pac_boy".
        seed: int >= 0. SB3's model gets it as is (its network, training env, replay
            sampling and exploration); the learner's ``act`` stream and the evaluation
            phases derive from it (:mod:`baselines.common.seeding`).
        size: Catch screen size N (ignored for Pac-Boy).
        device: torch device of the networks ("cpu", "cuda", ...). Bit-exact continuation
            after :meth:`load` is tested on CPU only.
        eval_epsilon: epsilon of the evaluation policy (default greedy, see :meth:`evaluate`).
        eval_seed_base: evaluation phase k resets its env with seed ``eval_seed_base + k``
            (default :func:`~baselines.common.seeding.default_eval_seed_base`,
            ``1_000_000 * (seed + 1)``, disjoint from the training seeds).
        num_threads: ``torch.set_num_threads`` value set at construction (1: fastest on a
            small CPU, see the performance notes); None leaves torch's setting alone.
        **hyper_parameters: overrides of :func:`paper_config` (e.g. ``learning_starts=500``).
    """

    def __init__(
        self,
        variant: str = "dqn_clipped",
        env: str = "catch",
        seed: int = 0,
        size: int = 24,
        device: str = "cpu",
        eval_epsilon: float = EVAL_EPSILON,
        eval_seed_base: int | None = None,
        num_threads: int | None = 1,
        **hyper_parameters: Any,
    ) -> None:
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
        if not 0.0 <= eval_epsilon <= 1.0:
            raise ValueError(f"eval_epsilon must be in [0, 1], got {eval_epsilon}")
        super().__init__(seed)
        self.name = variant
        self.env_name = env
        self.config = paper_config(env, **hyper_parameters)
        self.size = int(size)
        self.device = str(device)
        self.eval_epsilon = float(eval_epsilon)
        self.eval_seed_base = default_eval_seed_base(self.seed) if eval_seed_base is None else int(eval_seed_base)
        self.num_threads = num_threads
        if num_threads is not None:
            torch.set_num_threads(num_threads)
        self._cuda = torch.device(self.device).type == "cuda"
        self._eval_phase = 0
        self.streams = SeedStreams(self.seed, STREAMS)
        self._act_rng = self.streams.generator("act")
        self._fruits: FruitCounter | None = None
        self._eval_env = self._make_env()
        if env == "pac_boy":
            self._fruits = self._eval_env = FruitCounter(self._eval_env)
        outer = capture_global_rng(self._cuda)
        self.model = self._new_model()  # seeds the global RNGs: keep them as ours, give the caller theirs back
        self._rng_states = capture_global_rng(self._cuda)
        restore_global_rng(outer)

    def _make_env(self) -> gym.Env:
        if self.env_name == "catch":
            return gym.make("soc_envs/Catch-v0", size=self.size)
        return gym.make("soc_envs/PacBoy-v0")

    @property
    def _model_class(self) -> type[DQN]:
        return ClippedDQN if self.name == "dqn_clipped" else ScaledDQN

    def _new_model(self) -> DQN:
        cfg = self.config
        env = self._make_env()
        if self.name == "dqn_clipped":
            env = ClippedReward(env, -1.0, 1.0)
        kwargs: dict[str, Any] = {}
        if self.name == "dqn_scaled":
            kwargs = {"popart_beta": cfg.popart_beta, "popart_sigma_min": cfg.popart_sigma_min}
        optimizer = {"alpha": cfg.rms_alpha, "eps": cfg.rms_eps, "momentum": cfg.momentum}
        model = self._model_class(
            "CnnPolicy",
            DummyVecEnv([lambda: Monitor(env)]),
            learning_rate=cfg.learning_rate,
            buffer_size=cfg.buffer_size,
            learning_starts=cfg.learning_starts,
            batch_size=cfg.batch_size,
            gamma=cfg.gamma,
            train_freq=cfg.train_freq,
            gradient_steps=1,
            target_update_interval=cfg.target_update,
            max_grad_norm=cfg.max_grad_norm,
            policy_kwargs=paper_policy_kwargs(optimizer_class=RMSprop, optimizer_kwargs=optimizer),
            # the learner's seed itself, not a SeedStreams child: SB3 seeds every stream it
            # uses (global python / numpy / torch, action space, env) from this one int, so
            # our run is SB3's run for this seed
            seed=self.seed,
            device=self.device,
            **kwargs,
        )
        model.epsilon_schedule = cfg.epsilon_schedule
        model.exploration_rate = model.epsilon_schedule(0)
        return model

    @contextmanager
    def _own_streams(self) -> Iterator[None]:
        """Swap the learner's global RNG states in (and the caller's back out afterwards)."""
        outer = capture_global_rng(self._cuda)
        restore_global_rng(self._rng_states)
        try:
            yield
        finally:
            self._rng_states = capture_global_rng(self._cuda)
            restore_global_rng(outer)

    @property
    def training_epsilon(self) -> float:
        """The epsilon of the next training step."""
        return float(self.model.exploration_rate)

    def train(self, steps: int) -> None:
        """``learn(steps, reset_num_timesteps=False)``: episodes continue across calls.

        Raises:
            ValueError: if ``steps`` is negative or not a multiple of ``train_freq``.
        """
        steps = check_int("steps", steps, minimum=0)
        if steps % self.config.train_freq:
            raise ValueError(f"steps must be a multiple of train_freq={self.config.train_freq} and >= 0, got {steps}")
        with self._own_streams():
            self.model.learn(steps, reset_num_timesteps=False, log_interval=None)
        self.env_steps = int(self.model.num_timesteps)

    def _greedy(self, observation: np.ndarray) -> int:
        obs = torch.as_tensor(np.asarray(observation)[None], device=self.model.device)
        with torch.no_grad():
            return int(self.model.q_net(obs).argmax(dim=1)[0])

    def act(self, observation: np.ndarray, explore: bool = False) -> int:
        """The action for one flat observation (``uint8[C, H, W]``).

        ``explore=False``: greedy. ``explore=True``: epsilon-greedy with the current training
        epsilon, drawn from the learner's own ``act`` stream (never the training streams).
        """
        if explore and self._act_rng.random() < self.training_epsilon:
            return int(self._act_rng.integers(self.model.action_space.n))
        return self._greedy(observation)

    def evaluate(self, steps: int) -> EvalResult:
        """Play ``steps`` steps epsilon-greedily (``eval_epsilon``, default greedy) on the evaluation env.

        The paper's table gives no evaluation epsilon; the default is the suite's one
        evaluation policy, :data:`baselines.common.evaluation.EVAL_EPSILON` (greedy, as the
        authors' group's code; ``docs/protocol.md``). ``eval_epsilon=0.05`` is DQN's Atari
        protocol. Phase k resets the (unclipped)
        evaluation env with seed ``evaluation_seed(eval_seed_base, k)`` and draws its coin
        flips from ``evaluation_generator`` of that seed, so a phase depends only on the
        network and k. Pac-Boy's ``upper_bound`` is the mean fruit count at the start of
        the completed episodes.
        """
        steps = check_int("steps", steps, minimum=0)
        seed = evaluation_seed(self.eval_seed_base, self._eval_phase)
        self._eval_phase += 1
        rng = evaluation_generator(seed)
        num_actions = int(self.model.action_space.n)

        def policy(observation: np.ndarray) -> int:
            if rng.random() < self.eval_epsilon:
                return int(rng.integers(num_actions))
            return self._greedy(observation)

        if self._fruits is not None:
            self._fruits.starts.clear()
        result = evaluate_flat(self._eval_env, policy, steps, seed)
        if self._fruits is not None:
            counted = self._fruits.starts[: result.episodes]
            result.upper_bound = float(np.mean(counted)) if counted else math.nan
        return result

    def _state(self) -> dict[str, Any]:
        return {
            "format": _FORMAT,
            "init": {
                "variant": self.name,
                "env": self.env_name,
                "seed": self.seed,
                "size": self.size,
                "device": self.device,
                "eval_epsilon": self.eval_epsilon,
                "eval_seed_base": self.eval_seed_base,
                "num_threads": self.num_threads,
                "hyper_parameters": dataclasses.asdict(self.config),
            },
            "learner": {
                "env_steps": self.env_steps,
                "eval_phase": self._eval_phase,
                "act_rng": self._act_rng,
                "global_rng": self._rng_states,  # python / numpy legacy / torch (/ cuda), SB3's streams
            },
            "model": model_state(self.model),
            "train_env": train_env_state(self.model.get_env()),
        }

    def save(self, path: str | Path) -> None:
        """Write a checkpoint (one :func:`~baselines.common.checkpoint.save_checkpoint` file, atomically)."""
        save_checkpoint(path, CHECKPOINT_NAME, self._state())

    @classmethod
    def load(cls, path: str | Path, device: str | None = None) -> SB3DQNLearner:
        """Rebuild a learner written by :meth:`save` (on ``device`` if given, else the saved one).

        A fresh learner is built from the saved config, as the constructor builds one, and
        the saved state is put into it; nothing in the file is executed.

        Raises:
            CheckpointError: the file is missing, truncated or corrupted, another learner's,
                or does not hold a complete state of this learner.
        """
        state = load_checkpoint(path, CHECKPOINT_NAME)
        try:
            version = state.get("format") if isinstance(state, dict) else None
            if version != _FORMAT:
                raise CheckpointError(f"{path}: SB3 DQN state format {version!r}, this code reads {_FORMAT}")
            init = dict(state["init"])
            hyper_parameters = dict(init.pop("hyper_parameters"))
            if device is not None:
                init["device"] = device
            learner = cls(**init, **hyper_parameters)
            learner._restore(state)
        except CheckpointError:
            raise
        except (KeyError, IndexError, TypeError, ValueError, AttributeError, RuntimeError) as error:
            raise CheckpointError(
                f"{path}: not a complete {CHECKPOINT_NAME} checkpoint ({type(error).__name__}: {error})"
            ) from error
        return learner

    def _restore(self, state: dict[str, Any]) -> None:
        """Put a saved state into this freshly built learner (the env first: it shares the action space)."""
        load_train_env_state(self.model.get_env(), state["train_env"])
        load_model_state(self.model, state["model"])
        own = state["learner"]
        self.env_steps = int(own["env_steps"])
        self._eval_phase = int(own["eval_phase"])
        self._act_rng.bit_generator.state = own["act_rng"].bit_generator.state
        rng_states = {**self._rng_states, **own["global_rng"]}  # a CPU checkpoint on CUDA: fresh CUDA states
        if not self._cuda:
            rng_states.pop("cuda", None)
        outer = capture_global_rng(self._cuda)
        try:
            restore_global_rng(rng_states)  # fails here, not at the next train, on a bad state
        finally:
            restore_global_rng(outer)
        self._rng_states = rng_states


def main(argv: list[str] | None = None) -> None:
    """Train one learner for a few epochs, printing one JSON line per epoch (``python -m baselines.sb3.dqn``)."""
    import argparse
    import json

    from baselines.common.learner import run_epochs

    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--variant", choices=VARIANTS, default="dqn_clipped")
    parser.add_argument("--env", choices=ENVS, default="catch")
    parser.add_argument("--size", type=int, default=24, help="Catch screen size")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--epochs", type=int, default=5)
    parser.add_argument("--train-steps", type=int, default=1000, help="training steps per epoch")
    parser.add_argument("--eval-steps", type=int, default=1000, help="evaluation steps per epoch")
    parser.add_argument("--learning-starts", type=int, default=None, help="default: the paper config's")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--save", default=None, help="checkpoint written after every epoch")
    args = parser.parse_args(argv)
    overrides = {} if args.learning_starts is None else {"learning_starts": args.learning_starts}
    learner = SB3DQNLearner(args.variant, args.env, args.seed, size=args.size, device=args.device, **overrides)
    for record in run_epochs(learner, args.epochs, args.train_steps, args.eval_steps):
        if args.save:
            learner.save(args.save)
        print(json.dumps(record.as_row()), flush=True)


if __name__ == "__main__":
    main()
