"""The one driver of every batched table learner: B games of a numpy core, greedy evaluation, checkpoints.

:class:`BatchedTableLearner` plays ``num_envs`` (B) games of a batched core of
:mod:`soc_envs.core` directly (no env wrapper), reset automatically when they end
(:class:`AutoResetGames`), and does what every table learner does alike:

- training: per batch step, the :class:`~baselines.common.training_schedule.TrainingSchedule`
  says which agents learn, the behaviour policy acts on the exploration stream, the games
  step, the learning agents update from the batch transition;
- evaluation: phase k plays ``steps`` greedy steps on one fresh game whose generator is
  seeded :func:`~baselines.common.seeding.evaluation_seed` (``eval_seed_base + k``,
  default ``EVAL_SEED_STRIDE * (seed + 1)``), as the PettingZoo env seeds itself in
  ``reset(seed=...)``; ties are drawn from that generator's child stream, as the env's
  aggregator draws them;
- seeding: the named streams :data:`STREAMS` of :class:`~baselines.common.seeding.SeedStreams`;
- checkpoints: :meth:`~BatchedTableLearner.save` / :meth:`~BatchedTableLearner.load`
  through :mod:`baselines.common.checkpoint` (JSON and ``.npy`` arrays, nothing executable).

A subclass (one per game and learner) supplies the game-specific hooks: the core
(``_reset``, ``_reset_rows``, ``_step``), the behaviour policy (``_behave``), one batch
update (``_learn``), its constructor arguments (``_config``) and learned arrays
(``_arrays``); optionally per-episode statistics (``_episode_start``, ``_episode_step``)
and state of its own (``_extra_state``, ``_load_extra_state``). :class:`PacBoyTableLearner`
binds the driver to Pac-Boy for the SoC tabular and the linear learner.

Checkpoint state (the tree :func:`~baselines.common.checkpoint.save_checkpoint` writes):
``config`` (the constructor's keyword arguments, plain JSON values), ``arrays`` (the learned
arrays by name), ``env_steps``, ``eval_phase``, ``train`` (the training games' core state,
its dataclass fields as arrays, and their ``BatchUniforms.state_dict()``), ``explore`` and
``act`` (``BatchUniforms.state_dict()``), ``extra`` (the subclass's own, or None).
:meth:`~BatchedTableLearner.load` builds ``cls(**config)`` and puts the rest back in place,
so training after a load equals uninterrupted training bit for bit.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from abc import abstractmethod
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from baselines.common.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from baselines.common.exploration import LinearSchedule
from baselines.common.learner import EvalResult, Learner
from baselines.common.seeding import SeedStreams, default_eval_seed_base, evaluation_seed
from baselines.common.training_schedule import PARALLEL, CyclicParallelWarning, make_schedule
from baselines.tabular.updates import epsilon_greedy
from soc_envs.core import pac_boy
from soc_envs.core._validate import check_int
from soc_envs.core.pac_boy import PacBoyConfig, PacBoyState, PacBoyStep
from soc_envs.core.rng import BatchUniforms, generators_from_seeds
from soc_envs.dependency import AgentSpec, Decomposition, DependencyGraph

STREAMS = ("train", "explore", "pretrain", "pretrain_explore", "act")
"""The random streams of every table learner, in their fixed order (:class:`SeedStreams` positions).

``train``: the training games; ``explore``: the behaviour policy's draws; ``pretrain`` and
``pretrain_explore``: the games and random actions of :meth:`SoCTabularPacBoy.pretrain`;
``act``: ties and exploration of ``act``. Each is B generators (one per game) except ``act``
(one). A learner that never pre-trains leaves those two streams unused.
"""

UPPER_BOUND = "upper_bound"
"""The per-episode statistic that goes to :attr:`EvalResult.upper_bound` instead of ``extra``."""

FLAT_AGENT = "flat"


def flat_graph(name: str) -> DependencyGraph:
    """The dependency graph of a flat learner: one agent, ``"flat"``, that drives everything."""
    return Decomposition(name, (AgentSpec(FLAT_AGENT, {"state"}, {"state"}, {"flat"}),), {"flat": {"state"}}).graph()


class AutoResetGames:
    """B games of one batched core, each reset as soon as it ends (terminated or truncated).

    Args:
        reset: ``reset(uniforms) -> state``: initial states of ``uniforms.batch_size`` games.
        reset_rows: ``reset_rows(state, uniforms, rows)``: reset games ``rows`` (int64[R]) in place.
        step: ``step(state, actions, uniforms) -> outcome``, ``outcome`` with ``state`` (the
            next state) and bool[B] ``terminated`` / ``truncated``; it must not modify ``state``.
        generators: one generator per game (used as they are, not copied).
    """

    def __init__(
        self,
        reset: Callable[[BatchUniforms], Any],
        reset_rows: Callable[[Any, BatchUniforms, np.ndarray], None],
        step: Callable[[Any, np.ndarray, BatchUniforms], Any],
        generators: Sequence[np.random.Generator],
    ) -> None:
        self._reset_rows, self._step = reset_rows, step
        self.uniforms = BatchUniforms(generators)
        self.state = reset(self.uniforms)

    def step(self, actions: np.ndarray) -> Any:
        """Step every game with ``actions``; games that ended restart.

        Returns the core's outcome, whose ``state`` is the next state *before* any reset
        (what Q-learning bootstraps from); ``self.state`` is the state after the resets.
        """
        outcome = self._step(self.state, actions, self.uniforms)
        if outcome.terminated.shape[0] == 1:  # one game: skip the index arrays while it plays on
            ended = np.zeros(1, dtype=np.int64) if outcome.terminated[0] or outcome.truncated[0] else ()
        else:
            ended = np.flatnonzero(outcome.terminated | outcome.truncated)
        if len(ended):
            self.state = outcome.state.copy()  # resets happen in place; keep the outcome intact
            self._reset_rows(self.state, self.uniforms, ended)
        else:
            self.state = outcome.state
        return outcome

    def state_dict(self) -> dict[str, Any]:
        """Plain data: ``state`` (the core state's fields, array copies) and ``uniforms`` (their state_dict)."""
        fields = {f.name: np.array(getattr(self.state, f.name)) for f in dataclasses.fields(self.state)}
        return {"state": fields, "uniforms": self.uniforms.state_dict()}

    def load_state_dict(self, saved: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`'s data; ValueError (before changing anything) if it is not of games like these."""
        current = {f.name: getattr(self.state, f.name) for f in dataclasses.fields(self.state)}
        fields = saved["state"]
        if not isinstance(fields, dict) or sorted(fields) != sorted(current):
            raise ValueError(f"game state fields {sorted(fields)} are not {sorted(current)}")
        for name, array in current.items():
            value = fields[name]
            if not isinstance(value, np.ndarray) or value.shape != array.shape or value.dtype != array.dtype:
                raise ValueError(f"game state field {name!r} is not {array.dtype}{list(array.shape)}")
        self.uniforms.load_state_dict(saved["uniforms"])  # checks before it changes anything
        self.state = type(self.state)(**{name: np.array(fields[name]) for name in current})


class Episode(NamedTuple):
    """A completed evaluation episode: flat score, length in steps, the learner's statistics of it."""

    score: float
    length: int
    stats: dict[str, float]


class BatchedTableLearner(Learner):
    """Driver of a learner that plays a batched numpy core directly (see the module docs).

    A subclass sets what its game hooks need (its game config) *before* calling this
    constructor: the constructor resets the training games.

    Args:
        seed: int >= 0; every random stream flows from it (:data:`STREAMS`).
        num_envs: B >= 1 training games stepped together; ``train(steps)`` needs a multiple of B.
        graph: the decomposition's dependency graph (:func:`flat_graph` for a flat learner).
        schedule: ``"parallel"`` or ``"coordinate_descent"`` (:func:`make_schedule`).
        phase_steps, rounds, groups: of coordinate descent; ``phase_steps`` a multiple of B.
        eval_seed_base: evaluation phase k is seeded ``eval_seed_base + k``; default
            :func:`default_eval_seed_base` of ``seed``.
    """

    epsilon_schedule: LinearSchedule
    """The behaviour policy's exploration over training env steps (read by the default :meth:`_epsilon`)."""

    def __init__(
        self,
        seed: int,
        num_envs: int,
        graph: DependencyGraph,
        schedule: str = PARALLEL,
        phase_steps: int = 10_000,
        rounds: int | None = None,
        groups: Sequence[Sequence[str]] | None = None,
        eval_seed_base: int | None = None,
    ) -> None:
        super().__init__(check_int("seed", seed, minimum=0))
        self.num_envs = check_int("num_envs", num_envs, minimum=1)
        self.graph = graph
        if isinstance(schedule, str):  # a numpy str_ too: keep the plain str
            schedule = str(schedule)
        self.schedule = make_schedule(schedule, graph, groups, phase_steps, rounds)
        if self.schedule.kind != PARALLEL and self.schedule.phase_steps % self.num_envs:
            raise ValueError(f"phase_steps ({phase_steps}) must be a multiple of num_envs ({self.num_envs})")
        self._everyone = frozenset(self.schedule.agents)
        if eval_seed_base is None:
            eval_seed_base = default_eval_seed_base(self.seed)
        self.eval_seed_base = check_int("eval_seed_base", eval_seed_base, minimum=0)
        self.eval_phase = 0
        self._streams = SeedStreams(self.seed, STREAMS)
        self._train = self._games(self._streams.generators("train", self.num_envs))
        self._explore = BatchUniforms(self._streams.generators("explore", self.num_envs))
        self._act_uniforms = BatchUniforms(self._streams.generators("act", 1))

    # -- the hooks ---------------------------------------------------------------------------
    @abstractmethod
    def _reset(self, uniforms: BatchUniforms) -> Any:
        """The core's initial states of ``uniforms.batch_size`` games."""

    @abstractmethod
    def _reset_rows(self, state: Any, uniforms: BatchUniforms, rows: np.ndarray) -> None:
        """Reset games ``rows`` (int64[R]) of ``state`` in place."""

    @abstractmethod
    def _step(self, state: Any, actions: np.ndarray, uniforms: BatchUniforms) -> Any:
        """The core's step outcome (``state``, ``reward``, ``terminated``, ``truncated``); ``state`` unchanged."""

    @abstractmethod
    def _behave(self, state: Any, epsilon: float, uniforms: BatchUniforms) -> np.ndarray:
        """The joint action of every game of ``state``, epsilon-greedy (epsilon 0: greedy, ties random)."""

    @abstractmethod
    def _learn(self, state: Any, actions: np.ndarray, outcome: Any, learning: frozenset[str]) -> None:
        """Update the ``learning`` agents from the batch transition ``state`` --``actions``--> ``outcome``.

        ``learning`` is the schedule's set of agent names, never empty (every agent when parallel).
        """

    @abstractmethod
    def _config(self) -> dict[str, Any]:
        """The constructor's keyword arguments (``seed`` included) as plain JSON values."""

    @abstractmethod
    def _arrays(self) -> dict[str, np.ndarray]:
        """Every learned array by name, the live arrays (a checkpoint's ``arrays``, loaded in place)."""

    def _epsilon(self) -> float:
        """The exploration rate of the next training step."""
        return self.epsilon_schedule(self.env_steps)

    def _episode_start(self, state: Any) -> dict[str, float]:
        """A new evaluation episode's statistics from its first state (mean per episode in the result).

        The key :data:`UPPER_BOUND` goes to ``EvalResult.upper_bound``, the others to ``extra``.
        """
        return {}

    def _episode_step(self, stats: dict[str, float], outcome: Any) -> None:
        """Add one evaluation step's ``outcome`` to the running episode's ``stats`` (in place)."""

    def _extra_state(self) -> Any:
        """State of the subclass's own for the checkpoint (checkpoint tree values), or None."""
        return None

    def _load_extra_state(self, extra: Any) -> None:
        """Put back what :meth:`_extra_state` returned."""

    # -- the Learner interface ---------------------------------------------------------------
    def train(self, steps: int) -> None:
        """Run ``steps`` training env steps (a multiple of ``num_envs``); the schedule says who learns."""
        steps = self._check_steps(steps)
        for _ in range(steps // self.num_envs):
            learning = self._learning()
            state = self._train.state
            actions = self._behave(state, self._epsilon(), self._explore)
            outcome = self._train.step(actions)
            if learning:
                self._learn(state, actions, outcome, learning)
            self.env_steps += self.num_envs

    def evaluate(self, steps: int) -> EvalResult:
        """Play ``steps`` steps greedily (ties random) on this phase's fresh evaluation game.

        ``score`` and ``steps_per_episode`` are means over the completed episodes (NaN if
        none), as are the learner's per-episode statistics (``upper_bound``, ``extra``).
        """
        steps = check_int("steps", steps, minimum=0)
        env_seed = evaluation_seed(self.eval_seed_base, self.eval_phase)
        self.eval_phase += 1
        # seeded as the PettingZoo env's reset(seed=env_seed) seeds its game and its aggregator
        generator = generators_from_seeds([env_seed])[0]
        game = self._games([generator])
        ties = BatchUniforms(generator.spawn(1))
        episodes = self._play_greedy(game, ties, steps)
        # the statistics' names: a completed episode's, else those a new episode would have
        names = list(episodes[0].stats if episodes else self._episode_start(game.state))
        stats = {name: _mean([e.stats[name] for e in episodes]) for name in names}
        upper_bound = stats.pop(UPPER_BOUND, None)
        return EvalResult(
            score=_mean([e.score for e in episodes]),
            steps_per_episode=_mean([e.length for e in episodes]),
            episodes=len(episodes),
            upper_bound=upper_bound,
            extra=stats,
        )

    def _play_greedy(self, game: AutoResetGames, ties: BatchUniforms, steps: int) -> list[Episode]:
        """Play ``steps`` greedy steps on the single game ``game`` (ties from ``ties``); a subclass may compile it."""
        episodes = []
        score, length, stats = 0.0, 0, self._episode_start(game.state)
        for _ in range(steps):
            outcome = game.step(self._behave(game.state, 0.0, ties))
            score += float(outcome.reward[0])
            length += 1
            self._episode_step(stats, outcome)
            if outcome.terminated[0] or outcome.truncated[0]:
                episodes.append(Episode(score, length, stats))
                score, length, stats = 0.0, 0, self._episode_start(game.state)
        return episodes

    def save(self, path: str | Path) -> None:
        """Write everything needed to continue exactly (a :mod:`baselines.common.checkpoint` file, atomically)."""
        save_checkpoint(path, self.name, self._state_dict())

    @classmethod
    def load(cls, path: str | Path) -> BatchedTableLearner:
        """Rebuild a learner written by :meth:`save`; it continues bit for bit.

        Raises:
            CheckpointError: the file is missing, truncated, corrupted, another learner's, or
                its state does not fit this learner (the message names the file).
        """
        state = load_checkpoint(path, cls.name)
        try:
            with warnings.catch_warnings():  # the warning was given when the run was built
                warnings.simplefilter("ignore", CyclicParallelWarning)
                learner = cls(**state["config"])
            learner._load_state_dict(state)
        except (KeyError, TypeError, ValueError) as error:
            message = " ".join(f"{type(error).__name__}: {error}".split())  # one line
            raise CheckpointError(f"{path}: not a loadable {cls.name!r} checkpoint ({message})") from None
        return learner

    # -- helpers -----------------------------------------------------------------------------
    def _games(self, generators: Sequence[np.random.Generator]) -> AutoResetGames:
        """``len(generators)`` games of this learner's core, reset, auto-resetting."""
        return AutoResetGames(self._reset, self._reset_rows, self._step, generators)

    def _learning(self) -> frozenset[str]:
        """The agents that learn at the next training step."""
        if self.schedule.kind == PARALLEL:
            return self._everyone  # one set for every step, not a new one per step
        return self.schedule.learners(self.env_steps)

    def _check_steps(self, steps: int) -> int:
        steps = check_int("steps", steps, minimum=0)
        if steps % self.num_envs:
            raise ValueError(f"steps ({steps}) must be a multiple of num_envs ({self.num_envs})")
        return steps

    def _base_config(self) -> dict[str, Any]:
        """The driver's constructor arguments every learner has."""
        return {"seed": self.seed, "num_envs": self.num_envs, "eval_seed_base": self.eval_seed_base}

    def _schedule_config(self) -> dict[str, Any]:
        """The schedule's constructor arguments, for a learner that lets one choose it."""
        s = self.schedule
        return {
            "schedule": str(s.kind),
            "phase_steps": s.phase_steps,
            "rounds": s.rounds,
            "groups": [[str(agent) for agent in group] for group in s.groups],
        }

    def _state_dict(self) -> dict[str, Any]:
        return {
            "config": self._config(),
            "arrays": dict(self._arrays()),
            "env_steps": self.env_steps,
            "eval_phase": self.eval_phase,
            "train": self._train.state_dict(),
            "explore": self._explore.state_dict(),
            "act": self._act_uniforms.state_dict(),
            "extra": self._extra_state(),
        }

    def _load_state_dict(self, state: dict[str, Any]) -> None:
        """Put a checkpoint's state into this freshly built learner (ValueError / KeyError if it does not fit)."""
        arrays, saved = self._arrays(), state["arrays"]
        if not isinstance(saved, dict) or sorted(saved) != sorted(arrays):
            raise ValueError(f"arrays {sorted(saved)} are not this learner's {sorted(arrays)}")
        for name, array in arrays.items():
            value = saved[name]
            if not isinstance(value, np.ndarray) or value.shape != array.shape or value.dtype != array.dtype:
                raise ValueError(f"array {name!r} is not {array.dtype}{list(array.shape)}")
            array[...] = value
        self.env_steps = check_int("env_steps", state["env_steps"], minimum=0)
        self.eval_phase = check_int("eval_phase", state["eval_phase"], minimum=0)
        self._train.load_state_dict(state["train"])
        self._explore.load_state_dict(state["explore"])
        self._act_uniforms.load_state_dict(state["act"])
        self._load_extra_state(state["extra"])


def _mean(values: list[float]) -> float:
    # The learners' scores, lengths and counts are integers, so the sum is exact and
    # the mean does not depend on the summation order.
    return float(np.mean(values)) if values else math.nan


class PacBoyTableLearner(BatchedTableLearner):
    """The driver bound to Pac-Boy's core (:mod:`soc_envs.core.pac_boy`), for SoC tabular and linear Q.

    Acting is epsilon-greedy on :meth:`q_values` (ties random); the schedule is parallel.
    Evaluation reports ``upper_bound`` (fruits at the start of an episode, the best mean
    score) and, in ``extra``, ``contacts_per_episode`` and ``fruits_per_episode`` (eaten).

    Args:
        seed, num_envs, eval_seed_base: see :class:`BatchedTableLearner`.
        max_steps: truncation of the game in steps (paper: 300).
        fruit_probability: chance of a fruit per fruit cell at reset (paper: 0.5).
        graph: the learner's dependency graph.
    """

    def __init__(
        self,
        seed: int,
        num_envs: int,
        max_steps: int,
        fruit_probability: float,
        eval_seed_base: int | None,
        graph: DependencyGraph,
    ) -> None:
        self.config = PacBoyConfig(fruit_probability=fruit_probability, max_steps=max_steps)
        super().__init__(seed, num_envs, graph, eval_seed_base=eval_seed_base)

    @abstractmethod
    def q_values(self, state: PacBoyState) -> np.ndarray:
        """float64[B, 4]: the learner's Q-values of the flat actions in each game of ``state``."""

    def _acting_q_values(self, state: PacBoyState) -> np.ndarray:
        """What :meth:`_behave` acts on (:meth:`q_values`); a subclass may serve it from a cache."""
        return self.q_values(state)

    def _reset(self, uniforms: BatchUniforms) -> PacBoyState:
        return pac_boy.reset(self.config, uniforms)

    def _reset_rows(self, state: PacBoyState, uniforms: BatchUniforms, rows: np.ndarray) -> None:
        pac_boy.reset_rows(self.config, state, uniforms, rows)

    def _step(self, state: PacBoyState, actions: np.ndarray, uniforms: BatchUniforms) -> PacBoyStep:
        return pac_boy.step(self.config, state, actions, uniforms)

    def _behave(self, state: PacBoyState, epsilon: float, uniforms: BatchUniforms) -> np.ndarray:
        return epsilon_greedy(self._acting_q_values(state), epsilon, uniforms)

    def _episode_start(self, state: PacBoyState) -> dict[str, float]:
        return {UPPER_BOUND: int(state.fruits.sum()), "contacts_per_episode": 0, "fruits_per_episode": 0}

    def _episode_step(self, stats: dict[str, float], outcome: PacBoyStep) -> None:
        stats["contacts_per_episode"] += int(outcome.contact.sum())
        stats["fruits_per_episode"] += int(outcome.eaten[0] >= 0)

    def _base_config(self) -> dict[str, Any]:
        return {
            **super()._base_config(),
            "max_steps": self.config.max_steps,
            "fruit_probability": self.config.fruit_probability,
        }
