"""The paper's flat DQN baselines over Stable-Baselines3: DQN-clipped and DQN-scaled.

:class:`SB3DQNLearner` implements :class:`baselines.common.learner.Learner` on the flat
Gymnasium views (``soc_envs/Catch-v0``, ``soc_envs/PacBoy-v0``) with the paper's network
(:mod:`baselines.sb3.extractors`):

- ``variant="dqn_clipped"``: SB3's DQN; the *training* env's rewards are clipped to
  [-1, 1] by :class:`ClippedReward` (DQN's Atari recipe). The evaluation env is not
  wrapped, so :meth:`~SB3DQNLearner.evaluate` reports the true flat score.
- ``variant="dqn_scaled"``: :class:`baselines.sb3.popart.PopArtDQN`, no clipping.

Hyper-parameters (:class:`SB3DQNConfig`, defaults :func:`paper_config` per env) are the
paper's table; where it is silent, the choices are ours and marked **decided** there.
Two changes to SB3's defaults keep the paper's protocol exact under repeated
``train`` calls (the benchmark's epochs):

- SB3 anneals epsilon as a function of the progress of one ``learn`` call, which restarts
  with every call; here epsilon is a function of the total training steps
  (:class:`StepEpsilonMixin`), so epochs continue the paper's schedule.
- ``train(steps)`` requires ``steps`` to be a multiple of ``train_freq``: SB3 collects
  ``train_freq`` steps per rollout, so any other count would overshoot.

Random streams: SB3 draws replay minibatches and epsilon coin flips from the *global*
numpy RNG (and seeds python's, numpy's and torch's). The learner owns a private copy of
those global states and swaps it in only while it trains, so learners sharing a process
do not disturb each other (or the caller), and a checkpoint holds the learner's exact
streams. The rest is per object: the action space's generator (random actions) and the
training env's generator (inside the pickled env).

Checkpoints (:meth:`~SB3DQNLearner.save`, one file, written atomically) hold the SB3 model
(weights, optimiser state, counters, ``_last_obs``, the Pop-Art statistics), the replay
buffer, the training env mid-episode (pickled), every RNG state and the evaluation phase
counter; on CPU, training after :meth:`~SB3DQNLearner.load` equals training without the
interruption bit for bit (tested).
"""

from __future__ import annotations

import dataclasses
import math
import pickle
import random
import tempfile
import zipfile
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
from baselines.common.atomic import atomic_writer
from baselines.common.evaluation import evaluate_flat
from baselines.common.exploration import LinearSchedule
from baselines.common.learner import EvalResult, Learner
from baselines.sb3.extractors import paper_policy_kwargs
from baselines.sb3.popart import PopArtDQN

VARIANTS = ("dqn_clipped", "dqn_scaled")
ENVS = ("catch", "pac_boy")
_FORMAT = 1
_EVAL_STREAM, _ACT_STREAM = 1, 2  # spawn keys of the learner's own generators


@dataclass(frozen=True)
class SB3DQNConfig:
    """Hyper-parameters of the SB3 DQN learners (the defaults are the paper's Catch column)."""

    buffer_size: int = 10_000
    """Replay memory in transitions (paper: Catch 10000, Pac-Boy 100000)."""
    batch_size: int = 32
    """Minibatch size (paper: 32)."""
    train_freq: int = 4
    """One gradient step every ``train_freq`` env steps (paper: Catch 4, Pac-Boy 1)."""
    target_update: int = 100
    """Target network copy every ``target_update`` env steps (paper: Catch 100, Pac-Boy 1000)."""
    gamma: float = 0.99
    """Discount (paper: Catch 0.99, Pac-Boy 0.9)."""
    learning_rate: float = 1e-3
    """RMSprop step size (paper: Catch 0.001, Pac-Boy 0.00025)."""
    momentum: float = 0.95
    """RMSprop momentum, torch's ``momentum`` argument (paper: 0.95)."""
    rms_alpha: float = 0.95
    """RMSprop decay of the mean squared gradient (**decided**: 0.95, DQN's "squared gradient
    momentum"; the paper gives none)."""
    rms_eps: float = 0.01
    """RMSprop term added to the root mean square (**decided**: 0.01, DQN's "min squared
    gradient"; torch adds it outside the square root)."""
    epsilon_initial: float = 1.0
    """Training epsilon at step 0 (paper: 1)."""
    epsilon_final: float = 0.01
    """Training epsilon after annealing (paper: Catch 0.01, Pac-Boy 0.1)."""
    epsilon_anneal_steps: int = 10_000
    """Env steps of the linear anneal, counted from step 0 (paper: Catch 10000, Pac-Boy 100000)."""
    learning_starts: int = 1_000
    """Uniformly random actions and no gradient step before this many env steps (**decided**,
    the paper is silent: a tenth of the replay memory, Catch 1000, Pac-Boy 10000)."""
    max_grad_norm: float = 10.0
    """Gradient norm clipping (**decided**: SB3's DQN default; the loss is SB3's Huber loss)."""
    popart_beta: float = 0.00025
    """DQN-scaled only: step size of the Pop-Art moment EMAs (paper: 0.00025)."""
    popart_sigma_min: float = 1e-4
    """DQN-scaled only: lower bound on the Pop-Art scale (see :mod:`baselines.sb3.popart`)."""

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
    if env == "catch":
        base = SB3DQNConfig()
    elif env == "pac_boy":
        base = SB3DQNConfig(
            buffer_size=100_000,
            train_freq=1,
            target_update=1_000,
            gamma=0.9,
            learning_rate=0.00025,
            epsilon_final=0.1,
            epsilon_anneal_steps=100_000,
            learning_starts=10_000,
        )
    else:
        raise ValueError(f"env must be one of {ENVS}, got {env!r}")
    return dataclasses.replace(base, **overrides)


class ClippedReward(gym.RewardWrapper):
    """Clip every reward to ``[low, high]`` (Gymnasium's ``ClipReward`` holds a lambda, which does not pickle).

    Args:
        env: the env to wrap.
        low, high: the bounds.
    """

    def __init__(self, env: gym.Env, low: float = -1.0, high: float = 1.0) -> None:
        super().__init__(env)
        self.low, self.high = float(low), float(high)

    def reward(self, reward: float) -> float:
        """The clipped reward."""
        return min(max(float(reward), self.low), self.high)


class _FruitCounter(gym.Wrapper):
    """Records the number of fruits at every reset of a flat Pac-Boy env (for ``upper_bound``)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.starts: list[int] = []

    def reset(self, **kwargs: Any) -> tuple[Any, dict]:
        obs, info = self.env.reset(**kwargs)
        self.starts.append(int(info["active_agents"][:-2].sum()))  # 75 fruit flags, then the 2 ghosts
        return obs, info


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


def _capture_global_rng(cuda: bool) -> dict[str, Any]:
    states = {"python": random.getstate(), "numpy": np.random.get_state(), "torch": torch.get_rng_state()}
    if cuda:
        states["cuda"] = torch.cuda.get_rng_state_all()
    return states


def _restore_global_rng(states: dict[str, Any]) -> None:
    random.setstate(states["python"])
    np.random.set_state(states["numpy"])
    torch.set_rng_state(states["torch"])
    if "cuda" in states:
        torch.cuda.set_rng_state_all(states["cuda"])


class SB3DQNLearner(Learner):
    """DQN-clipped or DQN-scaled (SB3) on flat Catch or flat Pac-Boy.

    Args:
        variant: "dqn_clipped" or "dqn_scaled" (also the learner's ``name``).
        env: "catch" or "pac_boy".
        seed: seeds the network, the training env, replay sampling and exploration, and
            the evaluation phases.
        size: Catch screen size N (ignored for Pac-Boy).
        device: torch device of the networks ("cpu", "cuda", ...). Bit-exact continuation
            after :meth:`load` is tested on CPU only.
        eval_epsilon: epsilon of the evaluation policy (see :meth:`evaluate`).
        eval_seed_base: evaluation phase k resets its env with seed ``eval_seed_base + k``
            (default ``1_000_000 * (seed + 1)``, disjoint from the training seeds).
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
        eval_epsilon: float = 0.05,
        eval_seed_base: int | None = None,
        num_threads: int | None = 1,
        **hyper_parameters: Any,
    ) -> None:
        self._configure(variant, env, seed, size, device, eval_epsilon, eval_seed_base, num_threads, hyper_parameters)
        outer = _capture_global_rng(self._cuda)
        self.model = self._new_model()  # seeds the global RNGs: keep them as ours, give the caller theirs back
        self._rng_states = _capture_global_rng(self._cuda)
        _restore_global_rng(outer)

    def _configure(
        self,
        variant: str,
        env: str,
        seed: int,
        size: int,
        device: str,
        eval_epsilon: float,
        eval_seed_base: int | None,
        num_threads: int | None,
        hyper_parameters: dict[str, Any],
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
        self.eval_seed_base = 1_000_000 * (self.seed + 1) if eval_seed_base is None else int(eval_seed_base)
        self.num_threads = num_threads
        if num_threads is not None:
            torch.set_num_threads(num_threads)
        self._cuda = torch.device(self.device).type == "cuda"
        self._eval_phase = 0
        self._act_rng = np.random.default_rng([self.seed, _ACT_STREAM])
        self._fruits: _FruitCounter | None = None
        self._eval_env = self._make_env()
        if env == "pac_boy":
            self._fruits = self._eval_env = _FruitCounter(self._eval_env)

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
            policy_kwargs=paper_policy_kwargs(optimizer_class=torch.optim.RMSprop, optimizer_kwargs=optimizer),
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
        outer = _capture_global_rng(self._cuda)
        _restore_global_rng(self._rng_states)
        try:
            yield
        finally:
            self._rng_states = _capture_global_rng(self._cuda)
            _restore_global_rng(outer)

    @property
    def training_epsilon(self) -> float:
        """The epsilon of the next training step."""
        return float(self.model.exploration_rate)

    def train(self, steps: int) -> None:
        """``learn(steps, reset_num_timesteps=False)``: episodes continue across calls.

        Raises:
            ValueError: if ``steps`` is negative or not a multiple of ``train_freq``.
        """
        steps = int(steps)
        if steps < 0 or steps % self.config.train_freq:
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
        """Play ``steps`` steps epsilon-greedily (``eval_epsilon``, default 0.05) on the evaluation env.

        The paper's table gives no evaluation epsilon for DQN; 0.05, as in DQN's Atari
        evaluation protocol, is our documented choice. Phase k resets the (unclipped)
        evaluation env with seed ``eval_seed_base + k`` and draws its coin flips from a
        generator seeded by the same number, so a phase depends only on the network and k.
        Pac-Boy's ``upper_bound`` is the mean fruit count at the start of the completed
        episodes.
        """
        seed = self.eval_seed_base + self._eval_phase
        self._eval_phase += 1
        rng = np.random.default_rng([seed, _EVAL_STREAM])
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
            "env_steps": self.env_steps,
            "eval_phase": self._eval_phase,
            "act_rng": self._act_rng.bit_generator.state,
            "global_rng": self._rng_states,
            "action_space_rng": self.model.action_space.np_random.bit_generator.state,
            "train_env": self.model.get_env(),
        }

    def save(self, path: str | Path) -> None:
        """Write a checkpoint (one zip file) atomically: a temporary file in the same folder, then a rename."""
        with tempfile.TemporaryDirectory() as tmp:
            self.model.save(Path(tmp) / "model.zip")
            self.model.save_replay_buffer(Path(tmp) / "replay_buffer.pkl")
            with atomic_writer(path, "wb", make_parents=True) as file, zipfile.ZipFile(file, "w") as archive:
                archive.writestr("learner.pkl", pickle.dumps(self._state(), protocol=pickle.HIGHEST_PROTOCOL))
                archive.write(Path(tmp) / "model.zip", "model.zip", zipfile.ZIP_STORED)
                archive.write(Path(tmp) / "replay_buffer.pkl", "replay_buffer.pkl", zipfile.ZIP_DEFLATED, 1)

    @classmethod
    def load(cls, path: str | Path, device: str | None = None) -> SB3DQNLearner:
        """Rebuild a learner written by :meth:`save` (on ``device`` if given, else the saved one)."""
        with zipfile.ZipFile(path) as archive, tempfile.TemporaryDirectory() as tmp:
            state = pickle.loads(archive.read("learner.pkl"))
            if state.get("format") != _FORMAT:
                raise ValueError(f"{path}: unknown checkpoint format {state.get('format')!r}")
            archive.extract("model.zip", tmp)
            archive.extract("replay_buffer.pkl", tmp)
            init = dict(state["init"])
            if device is not None:
                init["device"] = device
            learner = cls.__new__(cls)
            learner._configure(**init)
            outer = _capture_global_rng(learner._cuda)
            # no env here: SB3 would reseed it; the pickled env and _last_obs continue the episode
            model = learner._model_class.load(Path(tmp) / "model.zip", env=None, device=learner.device)
            model.set_env(state["train_env"], force_reset=False)
            model.load_replay_buffer(Path(tmp) / "replay_buffer.pkl")
            _restore_global_rng(outer)
        model.action_space.np_random.bit_generator.state = state["action_space_rng"]
        learner.model = model
        learner._rng_states = {**_capture_global_rng(learner._cuda), **state["global_rng"]}
        if not learner._cuda:
            learner._rng_states.pop("cuda", None)
        learner.env_steps = state["env_steps"]
        learner._eval_phase = state["eval_phase"]
        learner._act_rng.bit_generator.state = state["act_rng"]
        return learner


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
    # run the importable module's main, so that checkpoints name baselines.sb3.dqn's classes, not __main__'s
    from baselines.sb3.dqn import main as _main

    _main()
