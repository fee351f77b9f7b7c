"""The one seeding convention of every learner: named child streams of one ``SeedSequence``.

A learner seeded ``seed`` declares the names of its random streams once, in a fixed order
(a ``STREAMS`` tuple of its module). Stream number k is the k-th child of
``np.random.SeedSequence(seed)``, i.e. ``SeedSequence(seed, spawn_key=(k,))``, exactly
what ``SeedSequence(seed).spawn(n)[k]`` returns; a stream of B envs is that child's B
children, ``spawn_key=(k, j)``. Every stream is a pure function of ``(seed, name)``:
asking twice gives the same stream, and a name appended to ``STREAMS`` leaves the others
as they were. Integer seeds for libraries that take one (``torch.manual_seed``, an env's
``reset(seed=...)``) come from the stream too (:meth:`SeedStreams.int_seed`).

Evaluation is the same for every learner, so that two learners of one seed are evaluated
on the same games: phase k plays a fresh env reset with seed :func:`evaluation_seed`
(``EVAL_SEED_STRIDE * (seed + 1) + k`` by default, far from any training seed) and draws
its policy's coin flips (evaluation epsilon, ties) from :func:`evaluation_generator`
of that env seed, never from a training stream. A SoC learner whose ties are broken by
the env's aggregator uses the aggregator's own stream instead, as the env would.

Third-party algorithms (SB3) take the learner's ``seed`` itself: SB3 seeds all of its
own streams from one integer, so our SB3 runs are SB3's runs for that seed.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from soc_envs.core._validate import check_int

EVAL_SEED_STRIDE = 1_000_000
"""The default evaluation seed base of a learner seeded ``seed`` is ``EVAL_SEED_STRIDE * (seed + 1)``."""


class SeedStreams:
    """The named random streams of a learner seeded ``seed``.

    Args:
        seed: int >= 0, the root of every stream.
        names: the learner's stream names, in their fixed order (position k is stream k).
    """

    def __init__(self, seed: int, names: Sequence[str]) -> None:
        self.seed = check_int("seed", seed, minimum=0)
        self.names = tuple(names)
        if len(set(self.names)) != len(self.names) or not all(isinstance(n, str) for n in self.names):
            raise ValueError(f"stream names must be distinct strings, got {self.names}")

    def _key(self, name: str) -> int:
        if name not in self.names:
            raise ValueError(f"unknown random stream {name!r}; this learner has {self.names}")
        return self.names.index(name)

    def sequence(self, name: str) -> np.random.SeedSequence:
        """The ``SeedSequence`` of stream ``name`` (``SeedSequence(seed).spawn(n)[k]``)."""
        return np.random.SeedSequence(self.seed, spawn_key=(self._key(name),))

    def generator(self, name: str) -> np.random.Generator:
        """A fresh generator (PCG64) on stream ``name``."""
        return np.random.Generator(np.random.PCG64(self.sequence(name)))

    def generators(self, name: str, count: int) -> list[np.random.Generator]:
        """``count`` generators, the children of stream ``name`` (one per env of a batch)."""
        count = check_int("count", count, minimum=1)
        key = self._key(name)
        return [
            np.random.Generator(np.random.PCG64(np.random.SeedSequence(self.seed, spawn_key=(key, j))))
            for j in range(count)
        ]

    def int_seed(self, name: str) -> int:
        """An integer in [0, 2**32) drawn from stream ``name``, for a library that takes an int seed."""
        return int(self.sequence(name).generate_state(1)[0])


def default_eval_seed_base(seed: int) -> int:
    """``EVAL_SEED_STRIDE * (seed + 1)``: the evaluation phases of different seeds never overlap."""
    return EVAL_SEED_STRIDE * (check_int("seed", seed, minimum=0) + 1)


def evaluation_seed(eval_seed_base: int, phase: int) -> int:
    """The env reset seed of evaluation phase ``phase`` (0, 1, ...)."""
    return int(eval_seed_base) + int(phase)


def evaluation_generator(env_seed: int) -> np.random.Generator:
    """The evaluation policy's own generator for the phase whose env is reset with ``env_seed``.

    Seeded from ``[env_seed, 1]``, so it is not the env's own ``SeedSequence(env_seed)``.
    """
    return np.random.default_rng([int(env_seed), 1])
