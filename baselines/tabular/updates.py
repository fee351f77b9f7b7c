"""The table arithmetic every batched table learner shares: epsilon-greedy on batched uniforms, ordered updates.

Both are exact in the sense the learners need: :func:`epsilon_greedy` reads the uniforms
the way the envs' aggregators do (so a learner's greedy choice and the env's ``sum``
aggregator stay aligned draw for draw), and :func:`sequential_update` applies the B
updates of a batch step one after the other, in closed form, so that B = 1 is the online
learner and a larger B never loses an update.
"""

from __future__ import annotations

import numpy as np

from soc_envs.aggregators import argmax_one, argmax_random_ties, explore_one
from soc_envs.core.rng import BatchUniforms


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
