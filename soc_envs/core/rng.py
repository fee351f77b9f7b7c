"""Per-env random streams for batched cores.

Every env of a batch owns one ``np.random.Generator``. The batched cores need a few
uniforms per env and per step; calling B generators one by one each step would cost
more than the game itself, so each generator fills a block of uniforms at a time and
the core reads from the blocks with array indexing. What env ``i`` reads depends only
on its own generator and its own history of resets and steps, so a batch of B envs
gives exactly the trajectories of B single envs (B = 1) seeded the same way.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


class BatchUniforms:
    """Uniform [0, 1) draws for a batch of envs, one generator per env.

    Args:
        generators: one ``np.random.Generator`` per env (length B). They are used as
            they are (not copied): their state advances as blocks are read.
        block: how many uniforms each generator draws at a time.
    """

    def __init__(self, generators: Sequence[np.random.Generator], block: int = 256) -> None:
        if len(generators) == 0:
            raise ValueError("BatchUniforms needs at least one generator")
        for g in generators:
            if not isinstance(g, np.random.Generator):
                raise TypeError(f"expected np.random.Generator, got {type(g).__name__}")
        if block < 1:
            raise ValueError(f"block must be >= 1, got {block}")
        self.generators = list(generators)
        self.block = int(block)
        self._buffer = np.empty((len(self.generators), self.block), dtype=np.float64)
        for i, g in enumerate(self.generators):
            self._buffer[i] = g.random(self.block)
        self._position = np.zeros(len(self.generators), dtype=np.int64)

    def state_dict(self) -> dict:
        """What decides every later draw: each generator's state, the buffered blocks and the read positions.

        Plain data (dicts of ints, float64[B, block] and int64[B] copies), for checkpoints;
        :meth:`load_state_dict` puts it back.
        """
        return {
            "block": self.block,
            "generators": [g.bit_generator.state for g in self.generators],
            "buffer": self._buffer.copy(),
            "position": self._position.copy(),
        }

    def load_state_dict(self, state: dict) -> None:
        """Restore what :meth:`state_dict` returned, in place.

        The generator objects stay the same objects (their states are set), so whatever
        else holds them (an env's ``np_random``) follows. Raises ``ValueError`` (before
        changing anything) if ``state`` is not of a batch of this size and block.
        """
        buffer = np.asarray(state["buffer"], dtype=np.float64)
        position = np.asarray(state["position"], dtype=np.int64)
        generators = list(state["generators"])
        expected = (len(self.generators), self.block)
        if int(state["block"]) != self.block or buffer.shape != expected or position.shape != expected[:1]:
            raise ValueError(f"the state is of a batch of shape {buffer.shape}, this one is {expected}")
        if len(generators) != len(self.generators) or ((position < 0) | (position > self.block)).any():
            raise ValueError("the state's generators or read positions do not fit this batch")
        for generator, generator_state in zip(self.generators, generators, strict=True):
            generator.bit_generator.state = generator_state
        self._buffer[...] = buffer
        self._position[...] = position

    @property
    def batch_size(self) -> int:
        """B, the number of envs (and generators)."""
        return len(self.generators)

    def draw(self, count: int, rows: np.ndarray | None = None) -> np.ndarray:
        """Return ``float64[len(rows), count]`` uniforms, ``count`` fresh ones per row.

        Args:
            count: uniforms per row, at most ``block``.
            rows: int[R] env indices (default: every env, in order).
        """
        if count > self.block:
            raise ValueError(f"count {count} exceeds the block size {self.block}")
        if rows is None:
            if len(self.generators) == 1:  # a single env: no index arrays
                return np.array([self.draw_one(count)])
            return self._draw_all(count)
        if rows.size == 0:
            return np.empty((0, count), dtype=np.float64)
        start = self._position[rows]
        exhausted = rows[start + count > self.block]
        # Refill only the rows that ran out: amortised, at most one Python call per
        # env every block // count draws.
        for i in exhausted:
            self._buffer[i] = self.generators[i].random(self.block)
            self._position[i] = 0
        if exhausted.size:
            start = self._position[rows]
        # one flat gather (cheaper than 2-D fancy indexing); rows may repeat, as before
        flat = (rows * self.block + start)[:, None] + np.arange(count)
        values = self._buffer.reshape(-1)[flat]
        self._position[rows] = start + count
        return values

    def _draw_all(self, count: int) -> np.ndarray:
        """``draw(count)`` for every env in order: the same values, with slices for index arrays."""
        position = self._position
        for i in np.flatnonzero(position > self.block - count):  # refill the rows that ran out
            self._buffer[i] = self.generators[i].random(self.block)
            position[i] = 0
        base = position + np.arange(0, len(self.generators) * self.block, self.block)
        if count == 1:
            values = np.take(self._buffer, base)[:, None]
        else:
            values = np.take(self._buffer, base[:, None] + np.arange(count))
        position += count
        return values

    def draw_one(self, count: int) -> list[float]:
        """The next ``count`` uniforms of a single env (B = 1) as Python floats.

        Reads exactly what ``draw(count)[0]`` would (same values, same stream
        position afterwards); the scalar path of the B = 1 cores and aggregators.
        """
        if len(self.generators) != 1:
            raise ValueError(f"draw_one needs a batch of one env, got {len(self.generators)}")
        if count > self.block:
            raise ValueError(f"count {count} exceeds the block size {self.block}")
        start = int(self._position[0])
        if start + count > self.block:
            self._buffer[0] = self.generators[0].random(self.block)
            start = 0
        self._position[0] = start + count
        return self._buffer[0, start : start + count].tolist()

    def choice(self, counts: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Return ``int64[len(rows)]``: for each row, an index uniform in ``[0, counts)``.

        Args:
            counts: int[R] number of options per row, each >= 1.
            rows: int[R] env indices (default: every env).
        """
        u = self.draw(1, rows)[:, 0]
        return np.minimum((u * counts).astype(np.int64), counts - 1)


def generators_from_seeds(seeds: Sequence[int | None]) -> list[np.random.Generator]:
    """One generator per seed, built the way Gymnasium and PettingZoo seed an env."""
    from numpy.random import PCG64, SeedSequence

    return [np.random.Generator(PCG64(SeedSequence(s))) for s in seeds]
