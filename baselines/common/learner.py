"""The one interface every learner of ``baselines`` implements, and the epoch protocol.

A learner owns its training env (built from plain config values, so the benchmark can
build any learner on any env by name), and is seeded explicitly: every random stream it
uses (env, exploration, network initialisation, replay sampling) flows from ``seed``.

The interface:

- ``train(steps)``: run ``steps`` training env steps, learning as it goes; episodes
  continue across calls (an epoch boundary does not reset the env).
- ``act(observation, explore)``: the action(s) for one observation of the learner's
  public view: the PettingZoo dict of observations (SoC learners: returns the actions
  dict) or the flat Gymnasium observation (flat learners: returns an int).
- ``evaluate(steps)``: play ``steps`` env steps with the evaluation policy on an
  evaluation env of its own (seeded from the learner's seed, so evaluating never shifts
  the training streams) and return an :class:`EvalResult`.
- ``save(path)`` / ``load(path)``: everything needed to continue training exactly
  (tables, networks, optimiser state, schedules, RNG states, the training env's state).

:func:`run_epochs` drives the paper's protocol: N training steps, then M evaluation steps,
per epoch.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any


@dataclass
class EvalResult:
    """What an evaluation phase measured.

    Attributes:
        score: mean flat score per completed episode (NaN if none completed).
        steps_per_episode: mean length of the completed episodes, in steps.
        episodes: episodes completed within the evaluation steps.
        upper_bound: Pac-Boy only: mean number of fruits at the start of the completed
            episodes (the best achievable mean score); None elsewhere.
        extra: learner-specific measurements (e.g. ``comm_prob`` for Catch SoC).
    """

    score: float
    steps_per_episode: float
    episodes: int
    upper_bound: float | None = None
    extra: dict[str, float] = field(default_factory=dict)


@dataclass
class EpochRecord:
    """One row of a learning curve."""

    epoch: int
    env_steps: int
    wall_s: float
    score: float
    steps_per_episode: float
    episodes: int
    upper_bound: float | None
    extra: dict[str, float]

    @classmethod
    def of(cls, epoch: int, env_steps: int, wall_s: float, result: EvalResult) -> EpochRecord:
        """The record of epoch ``epoch`` whose evaluation gave ``result``."""
        return cls(
            epoch=epoch,
            env_steps=env_steps,
            wall_s=wall_s,
            score=result.score,
            steps_per_episode=result.steps_per_episode,
            episodes=result.episodes,
            upper_bound=result.upper_bound,
            extra=dict(result.extra),
        )

    def as_row(self) -> dict[str, Any]:
        """A flat dict (extra keys merged in), ready for a CSV writer."""
        row = asdict(self)
        row.update(row.pop("extra"))
        return row


class Learner(ABC):
    """Base class of every learner (see the module docs for the contract)."""

    name: str = "learner"

    def __init__(self, seed: int) -> None:
        self.seed = int(seed)
        self.env_steps = 0

    @abstractmethod
    def train(self, steps: int) -> None:
        """Run ``steps`` training env steps; ``self.env_steps`` grows by ``steps``."""

    @abstractmethod
    def act(self, observation: Any, explore: bool = False) -> Any:
        """The action(s) for ``observation`` of the learner's public env view."""

    @abstractmethod
    def evaluate(self, steps: int) -> EvalResult:
        """Play ``steps`` steps with the evaluation policy on the learner's evaluation env."""

    @abstractmethod
    def save(self, path: str | Path) -> None:
        """Write everything needed to continue training exactly."""

    @classmethod
    @abstractmethod
    def load(cls, path: str | Path) -> Learner:
        """Rebuild a learner written by :meth:`save`."""


def run_epochs(
    learner: Learner,
    epochs: int,
    train_steps: int,
    eval_steps: int,
    on_epoch: Callable[[EpochRecord], None] | None = None,
    first_epoch: int = 0,
) -> Iterator[EpochRecord]:
    """The paper's protocol: per epoch, ``train_steps`` training steps then ``eval_steps`` evaluation steps.

    Yields one :class:`EpochRecord` per epoch (``wall_s`` covers training and evaluation
    of that epoch); ``on_epoch`` is called with it too (e.g. to checkpoint).
    """
    for epoch in range(first_epoch, first_epoch + epochs):
        start = time.perf_counter()
        learner.train(train_steps)
        result = learner.evaluate(eval_steps)
        record = EpochRecord.of(epoch, learner.env_steps, time.perf_counter() - start, result)
        if on_epoch is not None:
            on_epoch(record)
        yield record
