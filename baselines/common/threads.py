"""One compute thread per process, for torch and for numpy's BLAS alike.

The paper's networks are small: a second thread costs more in hand-offs than it gains
(``docs/learners_dqn.md``), and with ``--jobs 2`` on two cores each worker already has a
core of its own. Our DQN acts through numpy (:mod:`baselines.dqn.numpy_forward`), whose
OpenBLAS starts its own threads for the larger products (Catch 84's dense layer): with both
cores busy that made an act 2-3x slower (the 2-core AMD EPYC VM). ``threadpoolctl`` sets
the BLAS limit at run time, after numpy is imported, which an environment variable cannot.
"""

from __future__ import annotations


def use_one_thread() -> None:
    """Limit torch and every BLAS numpy loaded to one thread each, for the rest of the process."""
    import torch
    from threadpoolctl import threadpool_limits

    torch.set_num_threads(1)
    threadpool_limits(limits=1, user_api="blas")
