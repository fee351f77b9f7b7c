"""The driver both Pac-Boy learners without a network share (SoC tabular, linear Q).

:class:`PacBoyCoreLearner` runs B training games on the batched numpy core with
auto-reset, evaluates greedily on fresh core games seeded like ``pac_boy_v0`` seeds
itself, and saves / loads exactly (one atomic pickle). Subclasses supply the value
function: ``q_values`` for acting and ``learn`` for one batched update.

Seeding: everything flows from ``seed`` through ``np.random.SeedSequence(seed)``: the
training envs, the exploration stream, the pre-training envs and the ``act`` stream
are independent children (see :func:`seed_streams`). Evaluation phase k plays on a
fresh core env seeded ``eval_seed_base + k``; ``eval_seed_base`` defaults to
``1_000_000 * (seed + 1)``, shared by both learners, so they are evaluated on the same games.
"""

from __future__ import annotations

import pickle
from abc import abstractmethod
from pathlib import Path
from typing import Any

import numpy as np

from baselines.common.atomic import atomic_writer
from baselines.common.learner import EvalResult, Learner
from soc_envs.aggregators import argmax_one, argmax_random_ties, explore_one
from soc_envs.core import pac_boy
from soc_envs.core._validate import check_int
from soc_envs.core.pac_boy import PacBoyConfig, PacBoyState, PacBoyStep
from soc_envs.core.rng import BatchUniforms, generators_from_seeds

EVAL_SEED_STRIDE = 1_000_000
"""Default ``eval_seed_base`` is ``EVAL_SEED_STRIDE * (seed + 1)``: phases of different seeds never overlap."""

PRETRAIN_CHOICES = ("ghosts", "fruits", "both")
CHECKPOINT_FORMAT = 1


# -- shared plumbing -----------------------------------------------------------------------


def seed_streams(seed: int, num_envs: int) -> dict[str, list[np.random.Generator]]:
    """The independent random streams of a learner seeded ``seed`` with ``num_envs`` envs.

    Returns:
        ``train`` and ``explore`` (one generator per training env), ``pretrain`` and
        ``pretrain_explore`` (likewise, for :meth:`SoCTabularPacBoy.pretrain`), ``act``
        (one generator, for ties and exploration in ``act``).
    """
    batch = check_int("num_envs", num_envs, minimum=1)
    counts = {"train": batch, "explore": batch, "pretrain": batch, "pretrain_explore": batch, "act": 1}
    children = np.random.SeedSequence(seed).spawn(len(counts))
    return {
        name: [np.random.Generator(np.random.PCG64(s)) for s in child.spawn(count)]
        for (name, count), child in zip(counts.items(), children, strict=True)
    }


def epsilon_greedy(scores: np.ndarray, epsilon: float, uniforms: BatchUniforms) -> np.ndarray:
    """int64[B]: argmax of ``scores`` (float[B, A]) with random ties, random with probability ``epsilon``.

    Reads the uniforms the way :mod:`soc_envs.aggregators` does (one per env for the
    tie, two more when ``epsilon > 0``), so a greedy choice here and the env's ``sum``
    aggregator stay aligned draw for draw.
    """
    if scores.shape[0] == 1 and uniforms.batch_size == 1:  # one env: the same draws on Python scalars
        action = explore_one(argmax_one(scores[0].tolist(), uniforms), epsilon, scores.shape[1], uniforms)
        return np.array([action], dtype=np.int64)
    best = argmax_random_ties(scores, uniforms)
    if epsilon == 0.0:
        return best
    num_actions = scores.shape[1]
    u = uniforms.draw(2)
    random_actions = np.minimum((u[:, 1] * num_actions).astype(np.int64), num_actions - 1)
    return np.where(u[:, 0] < epsilon, random_actions, best)


def sequential_update(
    table: np.ndarray, index: np.ndarray, target: np.ndarray, lr: float, distinct: bool = False
) -> None:
    """In place: ``table[i] += lr * (t - table[i])`` for each (i, t), applied in order.

    Updates that hit the same entry compose as they would one after the other, all
    targets being fixed beforehand: an entry hit k times with targets t_1 .. t_k becomes
    (1 - lr)^k q + sum_j lr (1 - lr)^(k - j) t_j. Vectorised (no loop over updates).

    Args:
        table: float64[N], a flat view of the table.
        index: int64[K] entries to update, in application order.
        target: float64[K] their targets.
        lr: the learning rate, in (0, 1].
        distinct: the caller knows that no entry repeats (skips the check).
    """
    if index.size == 0:
        return
    keep = 1.0 - lr
    if distinct:
        table[index] = keep * table[index] + lr * target
        return
    # stable: keeps application order within an entry; the stable order is unique, so
    # sorting 16-bit keys (numpy's radix sort, many times faster) gives the same permutation
    small = table.size <= 1 << 16 and index.min() >= 0
    keys = index.astype(np.uint16) if small else index
    order = np.argsort(keys, kind="stable")
    ordered = index[order]
    first = np.ones(index.size, dtype=bool)
    first[1:] = ordered[1:] != ordered[:-1]
    if first.all():  # no entry repeats (the common case): the same formula with k = 1
        table[index] = keep * table[index] + lr * target
        return
    index, target = ordered, target[order]
    if keep == 0.0 and not np.signbit(target).any():
        # lr = 1: each entry ends at its last target. The general formula below gives
        # exactly that here: the earlier targets enter as 0 * t = +0.0 and the old value
        # as 0 * q, which is +-0.0 for a finite q (so NaN for an infinite one, kept).
        last = np.append(first[1:], True)
        entries = index[last]
        if np.isfinite(table[entries]).all():
            table[entries] = target[last]
            return
    starts = np.flatnonzero(first)
    ends = np.append(starts[1:], index.size)
    sizes = ends - starts
    later = np.repeat(ends - 1, sizes) - np.arange(index.size)  # updates after this one
    # keep ** n from a table: the same power function on the same values as keep ** later,
    # evaluated once per distinct n (pow is slow, very slow at keep = 0)
    powers = keep ** np.arange(sizes.max() + 1)
    weighted = np.add.reduceat(lr * powers[later] * target, starts)
    entries = index[starts]
    table[entries] = powers[sizes] * table[entries] + weighted


def atomic_write(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (a temp file in the same folder, then ``os.replace``)."""
    with atomic_writer(path, "wb") as handle:
        handle.write(data)


class PacBoyEnvs:
    """B Pac-Boy games on the batched core, reset automatically when they end.

    Args:
        config: the game parameters.
        generators: one generator per env (used as they are, not copied).
    """

    def __init__(self, config: PacBoyConfig, generators: list[np.random.Generator]) -> None:
        self.config = config
        self.uniforms = BatchUniforms(generators)
        self.state = pac_boy.reset(config, self.uniforms)

    def step(self, actions: np.ndarray) -> PacBoyStep:
        """Step every env with ``actions`` (int[B]); envs that ended restart.

        Returns the step's outcome, whose ``state`` is the next state *before* any reset
        (what Q-learning bootstraps from); ``self.state`` is the state after the resets.
        """
        outcome = pac_boy.step(self.config, self.state, actions, self.uniforms)
        if outcome.terminated.shape[0] == 1:  # one env: skip the index arrays while it plays on
            ended = np.zeros(1, dtype=np.int64) if outcome.terminated[0] or outcome.truncated[0] else ()
        else:
            ended = np.flatnonzero(outcome.terminated | outcome.truncated)
        if len(ended):
            self.state = outcome.state.copy()  # resets happen in place; keep the outcome intact
            pac_boy.reset_rows(self.config, self.state, self.uniforms, ended)
        else:
            self.state = outcome.state
        return outcome


class PacBoyCoreLearner(Learner):
    """A Pac-Boy learner without a network: Q-values from the core state, numpy updates.

    Subclasses implement :meth:`q_values`, :meth:`_learn`, :meth:`_epsilon`,
    :meth:`_config`, :meth:`_tables` and :meth:`_set_tables`; this class owns the
    training envs (auto-reset), the exploration stream, evaluation and save / load.

    Args:
        seed: int >= 0; every random stream flows from it (:func:`seed_streams`).
        num_envs: B >= 1 envs trained at once; ``train(steps)`` steps them together, so
            ``steps`` must be a multiple of B.
        max_steps: truncation of the game in steps (paper: 300).
        fruit_probability: chance of a fruit per fruit cell at reset (paper: 0.5).
        eval_seed_base: evaluation phase k is seeded ``eval_seed_base + k``; default
            ``EVAL_SEED_STRIDE * (seed + 1)``.
    """

    def __init__(
        self,
        seed: int,
        num_envs: int = 1,
        max_steps: int = 300,
        fruit_probability: float = 0.5,
        eval_seed_base: int | None = None,
    ) -> None:
        super().__init__(check_int("seed", seed, minimum=0))
        self.num_envs = check_int("num_envs", num_envs, minimum=1)
        self.config = PacBoyConfig(fruit_probability=fruit_probability, max_steps=max_steps)
        if eval_seed_base is None:
            eval_seed_base = EVAL_SEED_STRIDE * (self.seed + 1)
        self.eval_seed_base = check_int("eval_seed_base", eval_seed_base, minimum=0)
        self.eval_phase = 0
        self._streams = seed_streams(self.seed, self.num_envs)
        self._train = PacBoyEnvs(self.config, self._streams["train"])
        self._explore = BatchUniforms(self._streams["explore"])
        self._act_uniforms = BatchUniforms(self._streams["act"])

    # -- what a subclass supplies ----------------------------------------------------------
    @abstractmethod
    def q_values(self, state: PacBoyState) -> np.ndarray:
        """float64[B, 4]: the learner's Q-values of the flat actions in each env of ``state``."""

    @abstractmethod
    def _learn(self, state: PacBoyState, actions: np.ndarray, outcome: PacBoyStep) -> None:
        """Update from the batch transition ``state`` --``actions``--> ``outcome``."""

    @abstractmethod
    def _epsilon(self) -> float:
        """The exploration rate of the next training step."""

    @abstractmethod
    def _config(self) -> dict[str, Any]:
        """The constructor's keyword arguments (``seed`` included) that rebuild this learner."""

    @abstractmethod
    def _tables(self) -> dict[str, np.ndarray]:
        """The learned arrays, by name."""

    @abstractmethod
    def _set_tables(self, tables: dict[str, np.ndarray]) -> None:
        """Install arrays returned by :meth:`_tables` (copies)."""

    def _train_q_values(self, state: PacBoyState) -> np.ndarray:
        """What the training loop acts on; a subclass may serve it from a cache."""
        return self.q_values(state)

    # -- the Learner interface -------------------------------------------------------------
    def train(self, steps: int) -> None:
        """Run ``steps`` training env steps (a multiple of ``num_envs``), learning at every step."""
        steps = self._check_steps(steps)
        for _ in range(steps // self.num_envs):
            state = self._train.state
            actions = epsilon_greedy(self._train_q_values(state), self._epsilon(), self._explore)
            outcome = self._train.step(actions)
            self._learn(state, actions, outcome)
            self.env_steps += self.num_envs

    def evaluate(self, steps: int) -> EvalResult:
        """Play ``steps`` steps greedily (ties random) on this phase's evaluation env.

        ``extra`` holds ``contacts_per_episode`` and ``fruits_per_episode`` (eaten) over
        the completed episodes.
        """
        steps = check_int("steps", steps, minimum=0)
        seed = self.eval_seed_base + self.eval_phase
        self.eval_phase += 1
        # seeded as pac_boy_v0.parallel_env().reset(seed=seed) seeds the game and its aggregator
        generator = generators_from_seeds([seed])[0]
        envs = PacBoyEnvs(self.config, [generator])
        ties = BatchUniforms(generator.spawn(1))
        episodes = self._play_greedy(envs, ties, steps)
        means = np.mean(episodes, axis=0) if episodes else np.full(5, np.nan)
        return EvalResult(
            score=float(means[0]),
            steps_per_episode=float(means[1]),
            episodes=len(episodes),
            upper_bound=float(means[2]),
            extra={"contacts_per_episode": float(means[3]), "fruits_per_episode": float(means[4])},
        )

    def _play_greedy(self, envs: PacBoyEnvs, ties: BatchUniforms, steps: int) -> list[tuple[float, int, int, int, int]]:
        """Play ``steps`` greedy steps on the single game ``envs`` (ties from ``ties``); a subclass may compile it.

        Returns:
            Per completed episode: (score, length, fruits at the start, contacts, fruits eaten).
        """
        episodes = []
        score, length, contacts, eaten = 0.0, 0, 0, 0
        upper = int(envs.state.fruits.sum())
        for _ in range(steps):
            outcome = envs.step(epsilon_greedy(self.q_values(envs.state), 0.0, ties))
            score += float(outcome.reward[0])
            length += 1
            contacts += int(outcome.contact.sum())
            eaten += int(outcome.eaten[0] >= 0)
            if outcome.terminated[0] or outcome.truncated[0]:
                episodes.append((score, length, upper, contacts, eaten))
                score, length, contacts, eaten = 0.0, 0, 0, 0
                upper = int(envs.state.fruits.sum())
        return episodes

    def save(self, path: str | Path) -> None:
        """Write everything needed to continue exactly (a pickle; load only files you trust).

        Holds the tables, the constructor's arguments, the training envs' core state
        with their ``BatchUniforms`` (generators, buffered draws and read positions), every
        other random stream, ``env_steps`` and the evaluation phase counter.
        """
        payload = {
            "format": CHECKPOINT_FORMAT,
            "learner": self.name,
            "config": self._config(),
            "tables": self._tables(),
            "runtime": self._runtime(),
        }
        atomic_write(path, pickle.dumps(payload, protocol=pickle.HIGHEST_PROTOCOL))

    @classmethod
    def load(cls, path: str | Path) -> PacBoyCoreLearner:
        """Rebuild a learner written by :meth:`save`; it continues bit for bit."""
        payload = pickle.loads(Path(path).read_bytes())
        if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
            raise ValueError(f"{path} is not a checkpoint of format {CHECKPOINT_FORMAT}")
        if payload.get("learner") != cls.name:
            raise ValueError(f"{path} holds a {payload.get('learner')!r} learner, not {cls.name!r}")
        learner = cls(**payload["config"])
        learner._set_tables(payload["tables"])
        learner._set_runtime(payload["runtime"])
        return learner

    # -- helpers ---------------------------------------------------------------------------
    def _check_steps(self, steps: int) -> int:
        steps = check_int("steps", steps, minimum=0)
        if steps % self.num_envs:
            raise ValueError(f"steps ({steps}) must be a multiple of num_envs ({self.num_envs})")
        return steps

    def _base_config(self) -> dict[str, Any]:
        return {
            "seed": self.seed,
            "num_envs": self.num_envs,
            "max_steps": self.config.max_steps,
            "fruit_probability": self.config.fruit_probability,
            "eval_seed_base": self.eval_seed_base,
        }

    def _runtime(self) -> dict[str, Any]:
        # pickled as objects: a Generator pickles with its full bit-generator state and
        # BatchUniforms with its buffered draws, so nothing is re-drawn on load
        return {
            "env_steps": self.env_steps,
            "eval_phase": self.eval_phase,
            "train": self._train,
            "explore": self._explore,
            "act": self._act_uniforms,
        }

    def _set_runtime(self, runtime: dict[str, Any]) -> None:
        self.env_steps = runtime["env_steps"]
        self.eval_phase = runtime["eval_phase"]
        self._train = runtime["train"]
        self._explore = runtime["explore"]
        self._act_uniforms = runtime["act"]
