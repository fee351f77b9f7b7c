"""Denormal floats flushed to zero for the span of a block (the CPU's FTZ/DAZ flags).

RMSprop's square averages of tiny gradients decay into the denormal range (below about
1.2e-38 in float32), where x86 CPUs take a slow microcode path for every ``sqrt`` and
multiply: flushing them made a Catch update 1.30-1.35x faster on the 2-core AMD EPYC VM
(``docs/speed.md``, "DQN levers"). It changes float bits only where a value would be
denormal; ``docs/results/dqn_fast_act_agreement.md`` checks that learning does not change.

The flags belong to the calling thread and so to everything it runs (numpy too), so
:func:`flushed_denormals` puts them back as it found them: a learner that flushes inside
its update leaves its caller's float semantics alone.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import torch

_SMALLEST_NORMAL = float(np.finfo(np.float32).tiny)


def flushing() -> bool:
    """Whether this thread flushes denormals now (a denormal product comes out as zero)."""
    return bool(np.float32(_SMALLEST_NORMAL) * np.float32(0.5) == 0)


@contextmanager
def flushed_denormals() -> Iterator[None]:
    """Flush denormals to zero inside the block, then restore the thread's previous setting.

    Where the CPU cannot flush (``torch.set_flush_denormal`` returns False: not x86 with
    SSE3), the block runs unchanged.
    """
    was_flushing = flushing()
    if was_flushing:
        yield
        return
    torch.set_flush_denormal(True)
    try:
        yield
    finally:
        torch.set_flush_denormal(False)
