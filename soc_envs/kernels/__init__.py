"""Compiled kernels for the hot loops of the vector envs and learners (optional: numba).

The batched numpy cores (:mod:`soc_envs.core`) are the reference implementation of every
game. A step of B games there is a few dozen numpy calls of about 1 µs each, so at small
and medium B the call overhead, not the arithmetic, sets the speed. The modules of this
package redo the same step as one loop compiled by numba (``pip install "soc-envs[fast]"``):
same rules, same random draws read from the same :class:`soc_envs.core.rng.BatchUniforms`
blocks, same float operations in the same order, so every backend gives the same
trajectory bit for bit (tested against the numpy cores).

Who uses them picks a backend with :func:`resolve_backend`:

- ``"numpy"``: the numpy cores only;
- ``"numba"``: the compiled kernels (``ValueError`` when numba is not installed);
- ``"auto"`` (the default): numba when it is importable, numpy otherwise. The
  environment variable ``SOC_ENVS_BACKEND`` (``numpy`` or ``numba``) overrides
  ``"auto"``, e.g. to time both on one install.

The kernel modules import numba at import time, so import them only after the backend
resolved to ``"numba"`` (``import soc_envs`` must not pay numba's ~0.3 s import). They
compile on first use and cache the machine code in :func:`cache_dir`, so only the first
process on a machine pays the compilation (a few seconds).
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import os
from pathlib import Path

BACKENDS = ("auto", "numpy", "numba")
"""The accepted ``backend`` values."""

ENV_VAR = "SOC_ENVS_BACKEND"


def numba_available() -> bool:
    """Whether numba can be imported (without importing it)."""
    return importlib.util.find_spec("numba") is not None


def resolve_backend(backend: str) -> str:
    """``"numpy"`` or ``"numba"``: the backend that ``backend`` (one of :data:`BACKENDS`) names.

    Raises:
        TypeError: ``backend`` is not a string.
        ValueError: an unknown name, ``"numba"`` without numba installed, or a bad
            ``SOC_ENVS_BACKEND`` value.
    """
    if not isinstance(backend, str):
        raise TypeError(f"backend must be a string, one of {BACKENDS}, got {type(backend).__name__} {backend!r}")
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose one of {BACKENDS}")
    if backend == "auto":
        forced = os.environ.get(ENV_VAR, "")
        if forced:
            if forced not in ("numpy", "numba"):
                raise ValueError(f"{ENV_VAR} must be 'numpy' or 'numba', got {forced!r}")
            backend = forced
        else:
            return "numba" if numba_available() else "numpy"
    if backend == "numba" and not numba_available():
        raise ValueError('backend="numba" needs numba: pip install "soc-envs[fast]" (or use backend="numpy")')
    return backend


def kernel_sources() -> list[Path]:
    """Every file of this package (its kernels and the helpers they compile in); nothing outside ``soc_envs``."""
    here = Path(__file__).resolve().parent
    return sorted(here.glob("*.py"))


@functools.cache
def cache_dir(extra_sources: tuple[str, ...] = ()) -> str:
    """The folder of the compiled kernels: one per version of the kernels' sources.

    numba's own cache checks only the source file of each function, but a kernel compiles
    in the helpers it calls from other files: edit one of those and the cached caller
    would still run the old code. So the folder is named after a hash of every kernel
    source of this package, plus ``extra_sources`` (the files of a kernel module outside
    it, e.g. a learner's, which compiles this package's helpers in): any edit gives a
    new, empty one. It lies under ``NUMBA_CACHE_DIR`` when that is set, else under
    ``$XDG_CACHE_HOME/soc-envs/numba`` (default ``~/.cache``).
    """
    digest = hashlib.sha256()
    for path in kernel_sources() + [Path(p).resolve() for p in extra_sources]:
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "soc-envs", "numba"
    )
    return os.path.join(base, digest.hexdigest()[:16])


def jit_with(*extra_sources: str):
    """A :func:`jit` whose cache folder also covers ``extra_sources`` (for kernel modules outside this package).

    A learner's kernel module calls ``jit = jit_with(__file__)``: its cache key is this
    package's sources plus its own file, so ``soc_envs`` never reads a file of ``baselines``.
    """
    sources = tuple(str(Path(p).resolve()) for p in extra_sources)

    def decorate(function):
        import numba
        from numba.core import config

        # numba picks a function's cache folder when it is decorated, from config.CACHE_DIR:
        # set for our kernels only, then put back (other numba code keeps the user's setting)
        previous, config.CACHE_DIR = config.CACHE_DIR, cache_dir(sources)
        try:
            # no fastmath: the kernels must round exactly as numpy does; no parallel: numba's
            # threads lose to one thread at these sizes on a 2-core machine (measured, notes)
            return numba.njit(cache=True, nogil=True)(function)
        finally:
            config.CACHE_DIR = previous

    return decorate


jit = jit_with()
"""``numba.njit(cache=True)`` of a function, cached in :func:`cache_dir` (for this package's kernel modules)."""
