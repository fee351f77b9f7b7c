"""A learner at its steady state, and its training and evaluation rates: what the run-time estimates rest on.

:func:`steady_learner` builds a method exactly as ``soc-bench run`` does, but with
exploration already at its final epsilon (so nearly every step runs the network, the
costly part of a long run) and learning started early; :func:`measure_rates` times
``train(T)`` and ``evaluate(E)`` after warming both up. ``benchmarks/budget_time.py``
multiplies the rates by the budgets; ``benchmarks/device_speed.py`` compares them across
devices.
"""

from __future__ import annotations

import time
from typing import Any

from baselines.bench.experiments import Method
from baselines.bench.registry import build_learner

STEADY: dict[str, dict[str, Any]] = {
    "dqn_clipped": {"epsilon_anneal_steps": 1, "learning_starts": 1_000},
    "dqn_scaled": {"epsilon_anneal_steps": 1, "learning_starts": 1_000},
    "linear": {"epsilon_anneal_steps": 0, "epsilon_initial": 0.0},
}
"""Keyword arguments that put a learner at its final exploration from the first step, learning early."""
WARMUP = 1_500
"""Training steps before timing: past every learner's (shortened) learning start."""
EVAL_WARMUP = 100
"""Evaluation steps before timing. The evaluation's first call builds its env and compiles its
kernels (numba), which a run pays once, not per epoch. Untimed, Pac-Boy's SoC tables measured
174 evaluation steps/s (a 1.6 h estimate per seed) where the paper-budget runs go at about 10^6."""
CLOCKS = {"cpu": time.process_time, "wall": time.perf_counter}
"""``cpu``: CPU seconds of this process (what other jobs on a shared machine disturb least);
``wall``: elapsed seconds (what a GPU run must be timed by: the GPU's work is not this process's CPU time)."""


def steady_learner(method: Method, seed: int, device: str = "cpu") -> Any:
    """``method``'s learner at its steady state (final epsilon, learning started early), on ``device``."""
    kwargs = dict(method.kwargs)
    kwargs.pop("pretrain", None)  # pre-training is timed as training steps (same loop, random policy)
    if method.learner in ("soc_dqn", "flat_dqn"):
        from baselines.dqn.agent import DQNConfig

        kwargs["config"] = DQNConfig(epsilon_anneal_steps=0, epsilon_initial=DQNConfig().epsilon_final)
    kwargs.update(STEADY.get(method.learner, {}))
    return build_learner(method.learner, kwargs, seed, device)


def measure_rates(
    method: Method, train: int, evaluate: int, device: str = "cpu", clock: str = "cpu"
) -> dict[str, float]:
    """Steady-state training and evaluation rates of ``method`` in env steps per second of ``clock``.

    Args:
        method: what to build (:func:`steady_learner`).
        train: training env steps timed (after :data:`WARMUP` untimed ones).
        evaluate: evaluation env steps timed (after at most :data:`EVAL_WARMUP` untimed ones).
        device: ``"cpu"`` or ``"cuda"``, for learners that take one.
        clock: a key of :data:`CLOCKS`. With ``"wall"`` on CUDA, the device is synchronised
            before each reading, so queued kernels count where they were queued.
    """
    if clock not in CLOCKS:
        raise ValueError(f"clock must be one of {sorted(CLOCKS)}, got {clock!r}")
    now = CLOCKS[clock]
    sync = _synchronise(device)
    learner = steady_learner(method, seed=0, device=device)
    learner.train(WARMUP)
    sync()
    start = now()
    learner.train(train)
    sync()
    train_rate = train / (now() - start)
    learner.evaluate(min(evaluate, EVAL_WARMUP))
    sync()
    start = now()
    learner.evaluate(evaluate)
    sync()
    eval_rate = evaluate / (now() - start)
    return {"train_steps_per_s": train_rate, "eval_steps_per_s": eval_rate}


def _synchronise(device: str) -> Any:
    if device == "cuda":
        import torch

        return torch.cuda.synchronize
    return lambda: None
