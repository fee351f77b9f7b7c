"""Kernels' access to :class:`soc_envs.core.rng.BatchUniforms` streams (numba), shared by every kernel module.

A stream reaches a kernel as three arguments: ``BatchUniforms._buffer`` (float64[B, block]),
``_position`` (int64[B]) and its generators as a ``numba.typed.List`` (:func:`stream`). A
draw is :func:`start_of`, then :func:`refill` when the row ran out: a row refills exactly
when ``BatchUniforms.draw`` would (``position > block - count``), from that row's own
``Generator.random(block)`` called in the compiled code (numba runs numpy's own C function
on the generator's state: same values, same generator state afterwards).

Import this module only once the backend resolved to ``"numba"`` (it imports numba).
"""

from __future__ import annotations

import weakref

import numpy as np
from numba import typed

from soc_envs.core.rng import BatchUniforms
from soc_envs.kernels import jit

_GENERATOR_LISTS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def stream(uniforms: BatchUniforms, most: int) -> tuple[np.ndarray, np.ndarray, typed.List] | None:
    """``(buffer, position, generators)`` of ``uniforms`` for the kernels; None if it is unusual.

    Args:
        uniforms: the stream.
        most: the most uniforms a kernel draws at once from it; a smaller block (where
            numpy raises) returns None.

    The typed list of generators is built once per ``BatchUniforms`` (kept while it lives,
    about 0.2 ms per 1000 generators). None (use numpy) also for a subclass or buffers that
    are not the plain float64 / int64 arrays ``BatchUniforms`` makes.
    """
    if type(uniforms) is not BatchUniforms or uniforms.block < most:
        return None
    buffer, position = uniforms._buffer, uniforms._position
    if buffer.dtype != np.float64 or not buffer.flags.c_contiguous or position.dtype != np.int64:
        return None
    if buffer.shape != (len(uniforms.generators), uniforms.block) or position.shape != (buffer.shape[0],):
        return None
    cached = _GENERATOR_LISTS.get(uniforms)
    if cached is None or cached[0] is not uniforms.generators or len(cached[1]) != len(uniforms.generators):
        cached = (uniforms.generators, typed.List(uniforms.generators))
        _GENERATOR_LISTS[uniforms] = cached
    return buffer, position, cached[1]


# The kernels called from Python take a stream as three arguments: a tuple holding a typed
# list costs numba's dispatcher ~50 us to type per call (three arguments: ~1 us, measured).
# Only the top-level kernels hold the typed list of generators, and they touch it only
# where a row ran out (once per ~100 draws): passing the list to a helper called per env
# costs an atomic reference-count pair per call (~45 ns, measured: a third of a step at
# B = 1024). So a draw is ``start_of`` (no list) and, when it says -1, ``refill``.
@jit
def start_of(position, row, count, block):
    """Index of ``count`` fresh uniforms in row ``row`` (position advanced); -1 if it must be refilled first.

    The refill rule of ``BatchUniforms.draw``: a row refills when ``position > block - count``.
    """
    start = position[row]
    if start > block - count:
        return -1
    position[row] = start + count
    return start


@jit
def refill(buffer, position, generators, row, count):
    """Refill row ``row`` from its generator (``Generator.random(block)``, as numpy) and take ``count`` at 0."""
    buffer[row, :] = generators[row].random(buffer.shape[1])
    position[row] = count
    return 0
