"""Numba kernels of :class:`~baselines.tabular.soc_pac_boy.SoCTabularPacBoy`: its train and evaluate loops, compiled.

Each batch step redoes, env by env, what the numpy learner does with whole arrays, with
the same float operations in the same order (so the Q tables come out bit for bit equal,
tested):

1. Q_sum of every env (fruit agents in slot order, then ``ghost_0 + ghost_1``) and the
   epsilon-greedy choice on it (:func:`soc_envs.kernels.pac_boy.decide_all`, the
   exploration stream);
2. the game step and the auto-reset of the games that ended (the training stream);
3. the fruit, then the ghost Q-learning updates of the batch, targets from the tables as
   they were before the update, applied as :func:`baselines.tabular.updates.sequential_update`
   applies them (:func:`sequential_update` here: its closed form, its lr = 1 shortcut, and
   numpy's pairwise summation inside ``np.add.reduceat``), each only for the groups that
   learn (``learn``: the learner's :meth:`~baselines.tabular.soc_pac_boy.SoCTabularPacBoy._learning`,
   less any group frozen after pre-training).

:func:`evaluate_kernel` plays the greedy policy on one game the same way.

Import only once the backend resolved to ``"numba"`` (this module imports numba).

The compiled code is cached in :func:`soc_envs.kernels.cache_dir`, a folder named after
the sources of every kernel module: editing :mod:`soc_envs.kernels.pac_boy`, whose
helpers these kernels compile in, recompiles them too.
"""

from __future__ import annotations

import math

import numpy as np

from soc_envs.core import pac_boy_maze as maze
from soc_envs.kernels import jit_with
from soc_envs.kernels.pac_boy import any_fruit, decide_all, flat_reward, reset_game, step_game
from soc_envs.kernels.streams import refill, start_of

jit = jit_with(__file__)  # the cache key covers this file and soc_envs's kernels (compiled in)

_FRUITS = maze.NUM_FRUITS
_GHOSTS = maze.NUM_GHOSTS
_CELLS = maze.NUM_CELLS
_ACTIONS = maze.NUM_ACTIONS
_PAIRWISE_BLOCK = 128
"""numpy's ``PW_BLOCKSIZE``: runs up to this length are summed with 8 accumulators, longer ones split."""


# -- numpy's arithmetic, reproduced ---------------------------------------------------------------
@jit
def max_over_actions(q):
    """``np.maximum`` folded over ``q`` (float64[A]): NaN wins; of equal values the later (signed zeros)."""
    best = q[0]
    for a in range(1, q.shape[0]):
        value = q[a]
        if best == best and not best > value:
            best = value
    return best


@jit
def _pairwise_block(values, start, count):
    """The pairwise sum of numpy for at most 128 values.

    Under 8 values: one by one from -0.0; else 8 interleaved accumulators combined as
    ``((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))``, then the rest one by one.
    """
    if count < 8:
        total = -0.0
        for i in range(start, start + count):
            total += values[i]
        return total
    r0, r1, r2, r3 = values[start], values[start + 1], values[start + 2], values[start + 3]
    r4, r5, r6, r7 = values[start + 4], values[start + 5], values[start + 6], values[start + 7]
    i = 8
    while i < count - count % 8:
        j = start + i
        r0 += values[j]
        r1 += values[j + 1]
        r2 += values[j + 2]
        r3 += values[j + 3]
        r4 += values[j + 4]
        r5 += values[j + 5]
        r6 += values[j + 6]
        r7 += values[j + 7]
        i += 8
    total = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < count:
        total += values[start + i]
        i += 1
    return total


@jit
def pairwise_sum(values, start, count):
    """The pairwise sum of numpy of ``values[start : start + count]`` (what ``np.add.reduce`` adds to a first element).

    Up to 128 values: :func:`_pairwise_block`; longer: the sum of the two halves (the first
    a multiple of 8 long), each summed so. numpy recurses; this walks the same tree with
    an explicit stack (numba's cache reloads recursive functions badly: it crashed).
    """
    if count <= _PAIRWISE_BLOCK:
        return _pairwise_block(values, start, count)
    depth = 64  # halving from 2**63 values: more than enough
    lo, size, half = np.empty(depth, np.int64), np.empty(depth, np.int64), np.empty(depth, np.int64)
    stage, left = np.zeros(depth, np.int64), np.empty(depth)  # stage 0: new, 1: left pending, 2: right pending
    top = 0
    lo[0], size[0] = start, count
    while True:
        if size[top] > _PAIRWISE_BLOCK:  # split: descend into the left half first
            h = size[top] // 2
            h -= h % 8
            half[top], stage[top] = h, 1
            top += 1
            lo[top], size[top], stage[top] = lo[top - 1], h, 0
            continue
        value = _pairwise_block(values, lo[top], size[top])
        top -= 1
        while top >= 0 and stage[top] == 2:  # a right half done: finish its parent
            value = left[top] + value
            top -= 1
        if top < 0:
            return value
        left[top], stage[top] = value, 2  # a left half done: now the right half
        top += 1
        lo[top], size[top], stage[top] = lo[top - 1] + half[top - 1], size[top - 1] - half[top - 1], 0


@jit
def segment_sum(values, count):
    """``np.add.reduceat(values[:count], [0])[0]``: the first value plus the pairwise sum of the others."""
    if count == 1:
        return values[0]
    return values[0] + pairwise_sum(values, 1, count - 1)


@jit
def _safe_shortcut(table, index, target, count):
    """``sequential_update``'s lr = 1 condition: no target with its sign bit set, every entry finite."""
    for i in range(count):
        if math.copysign(1.0, target[i]) < 0.0 or not np.isfinite(table[index[i]]):
            return False
    return True


@jit
def sequential_update(table, index, target, count, lr, distinct, powers, head, link, weights):
    """:func:`baselines.tabular.updates.sequential_update` of ``index[:count]``, ``target[:count]``.

    Args:
        table: float64[N], a flat view of the table, updated in place.
        index: int64[>= count], the entries to update, in application order.
        target: float64[>= count], their targets.
        count: how many updates.
        lr: the learning rate.
        distinct: the caller knows that no entry repeats.
        powers: float64[> count], ``(1 - lr) ** np.arange(...)`` computed by numpy (its
            vectorised ``pow`` can differ from a scalar one in the last bit).
        head: int64[N] scratch, all -1 (left so): first update of each entry.
        link: int64[>= count] scratch.
        weights: float64[>= count] scratch.
    """
    if count == 0:
        return
    keep = 1.0 - lr
    if distinct:
        for i in range(count):
            table[index[i]] = keep * table[index[i]] + lr * target[i]
        return
    # chain each entry's updates in application order: head[e] -> link[...] -> -1
    repeated = False
    for i in range(count - 1, -1, -1):
        entry = index[i]
        link[i] = head[entry]
        repeated |= head[entry] >= 0
        head[entry] = i
    if not repeated:  # every entry once: the same formula with k = 1
        for i in range(count):
            head[index[i]] = -1
            table[index[i]] = keep * table[index[i]] + lr * target[i]
        return
    shortcut = keep == 0.0 and _safe_shortcut(table, index, target, count)
    for i in range(count):
        entry = index[i]
        if head[entry] != i:  # not the entry's first update (or done)
            continue
        head[entry] = -1
        hits, j = 0, i
        while j >= 0:
            weights[hits] = target[j]
            hits += 1
            j = link[j]
        if shortcut:  # lr = 1: the entry ends at its last target
            table[entry] = weights[hits - 1]
            continue
        for m in range(hits):  # lr * keep ** (updates after this one) * target, as numpy's left-to-right product
            weights[m] = (lr * powers[hits - 1 - m]) * weights[m]
        table[entry] = powers[hits] * table[entry] + segment_sum(weights, hits)


# -- the training loop ----------------------------------------------------------------------------
@jit
def _active_slots(fruits, b, slots):
    """The fruit slots present in env ``b`` into ``slots[b]`` (in slot order); returns how many.

    Written without a branch per slot (a fruit is there or not at random, which a branch
    would mispredict half the time): every slot is stored, only present ones advance.
    """
    count = 0
    for s in range(_FRUITS):
        slots[b, count] = s
        count += fruits[b, s]
    return count


@jit
def _q_sum(b, pac, ghosts, slots, count, fruit_q, ghost_q, ghost_table_of, scores):
    """``SoCTabularPacBoy._q_sum`` of env ``b`` into ``scores[b]``: the fruit agents' sum, plus ghost_0 + ghost_1.

    The fruit agents ``slots[b, :count]`` are added one after the other from 0.0 (as
    ``np.bincount`` does; B = 1 starts from the first, which differs only in the sign of a
    zero sum, the same action).
    """
    for a in range(_ACTIONS):
        fruit = 0.0
        for i in range(count):
            fruit += fruit_q[slots[b, i], pac, a]
        ghost = ghost_q[ghost_table_of[0], pac, ghosts[b, 0], a]
        for g in range(1, _GHOSTS):
            ghost += ghost_q[ghost_table_of[g], pac, ghosts[b, g], a]
        scores[b, a] = fruit + ghost


@jit
def _fruit_updates(b, slots, count, pac, action, eaten, terminated, after_pac, fruit_q, settings, out, k):
    """Env ``b``'s fruit updates, one per fruit ``slots[b, :count]`` present before the step, into ``out`` at ``k``.

    ``out`` is ``(index int64[K], target float64[K])``, ``settings`` ``(fruit_reward, gamma)``;
    returns the new ``k``. A fruit eaten now, or the end of the game, ends the agent's
    episode: target r, no bootstrap.
    """
    index, target = out
    fruit_reward, gamma = settings
    for i in range(count):
        s = slots[b, i]
        own = eaten == s
        bootstrap = 0.0 if own or terminated else max_over_actions(fruit_q[s, after_pac])
        target[k] = fruit_reward * (1.0 if own else 0.0) + gamma * bootstrap
        index[k] = (s * _CELLS + pac) * _ACTIONS + action
        k += 1
    return k


@jit
def _ghost_updates(
    b, pac, ghosts0, action, contact, terminated, after_pac, after_ghosts, ghost_q, tables, rewards, out
):
    """Env ``b``'s two ghost updates into ``out`` (index int64[2B], target float64[2B]) at ``2b``, ``2b + 1``."""
    index, target = out
    ghost_reward, gamma = rewards
    for g in range(_GHOSTS):
        table = tables[g]
        bootstrap = 0.0 if terminated else max_over_actions(ghost_q[table, after_pac, after_ghosts[g]])
        target[2 * b + g] = ghost_reward * (1.0 if contact[b, g] else 0.0) + gamma * bootstrap
        index[2 * b + g] = ((table * _CELLS + pac) * _CELLS + ghosts0[g]) * _ACTIONS + action


@jit
def train_kernel(
    steps,
    state,
    game_buffer,
    game_position,
    game_generators,
    explore_buffer,
    explore_position,
    explore_generators,
    tables,
    settings,
    learn,
    fruit_powers,
    ghost_powers,
    heads,
):
    """``steps`` batch steps of ``SoCTabularPacBoy.train``, everything updated in place.

    Args:
        steps: batch steps to run (``train(steps * B)``).
        state: ``(pacboy int64[B], ghosts int64[B, 2], fruits bool[B, 75], t int64[B])``,
            the training games (after any reset), overwritten.
        game_buffer: float64[B, block], the training games' uniforms
            (:func:`soc_envs.kernels.streams.stream`).
        game_position: int64[B], their read positions.
        game_generators: their generators (typed list).
        explore_buffer: float64[B, block], the exploration stream's uniforms.
        explore_position: int64[B], their read positions.
        explore_generators: their generators (typed list).
        tables: ``(fruit_q float64[75, 76, 4], ghost_q float64[G, 76, 76, 4], ghost_table_of int64[2])``.
        settings: ``(probability, max_steps, fruit_reward, ghost_reward, epsilon, gamma,
            fruit_lr, ghost_lr)``.
        learn: ``(fruits, ghosts)``, bools: whether the fruit agents, the ghost agents
            learn (the numpy learner's ``_learn`` on :meth:`_learning`'s agents); a group
            that does not learn is neither read for targets nor written.
        fruit_powers: ``(1 - fruit_lr) ** np.arange(75 B + 1)``, computed by numpy.
        ghost_powers: ``(1 - ghost_lr) ** np.arange(2 B + 1)``, likewise.
        heads: ``(int64[fruit_q.size], int64[ghost_q.size])`` scratch of :func:`sequential_update`,
            all -1, and left so (kept by the caller: filling them costs more than a step at B = 1).
    """
    pacboy, ghosts, fruits, t = state
    fruit_q, ghost_q, ghost_table_of = tables
    probability, max_steps, fruit_reward, ghost_reward, epsilon, gamma, fruit_lr, ghost_lr = settings
    learn_fruits, learn_ghosts = learn
    batch = pacboy.shape[0]
    scores = np.empty((batch, _ACTIONS))
    actions = np.empty(batch, dtype=np.int64)
    slots, counts = np.empty((batch, _FRUITS), dtype=np.int64), np.empty(batch, dtype=np.int64)
    pac0, ghosts0 = np.empty(batch, dtype=np.int64), np.empty((batch, _GHOSTS), dtype=np.int64)
    contact, eaten = np.empty((batch, _GHOSTS), dtype=np.bool_), np.empty(batch, dtype=np.int64)
    ended = np.empty(batch, dtype=np.bool_)
    after_pac, after_ghosts = np.empty(batch, dtype=np.int64), np.empty((batch, _GHOSTS), dtype=np.int64)
    fruit_out = (np.empty(batch * _FRUITS, dtype=np.int64), np.empty(batch * _FRUITS))
    ghost_out = (np.empty(batch * _GHOSTS, dtype=np.int64), np.empty(batch * _GHOSTS))
    fruit_head, ghost_head = heads
    link, weights = np.empty(batch * _FRUITS, dtype=np.int64), np.empty(batch * _FRUITS)
    fruit_flat, ghost_flat = fruit_q.reshape(-1), ghost_q.reshape(-1)
    game = (game_buffer, game_position, game_generators)
    explore = (explore_buffer, explore_position, explore_generators)
    block = game_buffer.shape[1]
    for _ in range(steps):
        for b in range(batch):  # act: Q_sum and epsilon-greedy (the exploration stream)
            counts[b] = _active_slots(fruits, b, slots)
            _q_sum(b, pacboy[b], ghosts, slots, counts[b], fruit_q, ghost_q, ghost_table_of, scores)
        decide_all(scores, epsilon, explore, actions)
        for b in range(batch):  # play, and restart the games that ended (the training stream)
            pac0[b], ghosts0[b] = pacboy[b], ghosts[b]
            start = start_of(game_position, b, _GHOSTS, block)
            if start < 0:
                start = refill(game_buffer, game_position, game_generators, b, _GHOSTS)
            uniforms = game_buffer[b, start : start + _GHOSTS]
            eaten[b] = step_game(b, actions[b], pacboy, ghosts, fruits, t, contact, uniforms)
            after_pac[b], after_ghosts[b] = pacboy[b], ghosts[b]
            ended[b] = not any_fruit(fruits, b)  # terminated
            if ended[b] or t[b] >= max_steps:
                reset_game(b, state, probability, game)
        # learn: the fruit agents, then the ghost agents (those that learn)
        if learn_fruits:
            k = 0
            for b in range(batch):
                k = _fruit_updates(
                    b,
                    slots,
                    counts[b],
                    pac0[b],
                    actions[b],
                    eaten[b],
                    ended[b],
                    after_pac[b],
                    fruit_q,
                    (fruit_reward, gamma),
                    fruit_out,
                    k,
                )
            distinct = batch == 1  # one env's fruit agents own distinct slots
            sequential_update(
                fruit_flat, fruit_out[0], fruit_out[1], k, fruit_lr, distinct, fruit_powers, fruit_head, link, weights
            )
        if learn_ghosts:
            for b in range(batch):
                _ghost_updates(
                    b,
                    pac0[b],
                    ghosts0[b],
                    actions[b],
                    contact,
                    ended[b],
                    after_pac[b],
                    after_ghosts[b],
                    ghost_q,
                    ghost_table_of,
                    (ghost_reward, gamma),
                    ghost_out,
                )
            sequential_update(
                ghost_flat,
                ghost_out[0],
                ghost_out[1],
                batch * _GHOSTS,
                ghost_lr,
                False,
                ghost_powers,
                ghost_head,
                link,
                weights,
            )


@jit
def evaluate_kernel(
    steps, state, game_buffer, game_position, game_generators, tie_buffer, tie_position, tie_generators, tables, game
):
    """``BatchedTableLearner._play_greedy`` of this learner on one game (B = 1), state updated in place.

    Each step: Q_sum, the random-tie argmax (``epsilon_greedy(..., 0.0, ties)``), the game
    step and, when the episode ended, the reset. Scores are the float32 flat rewards added
    up in float64 one by one, as the numpy loop adds them.

    Args:
        steps: how many steps.
        state: ``(pacboy int64[1], ghosts int64[1, 2], fruits bool[1, 75], t int64[1])``.
        game_buffer: float64[1, block], the game's uniforms (:func:`soc_envs.kernels.streams.stream`).
        game_position: int64[1], their read position.
        game_generators: their generator (typed list).
        tie_buffer: float64[1, block], the tie stream's uniforms.
        tie_position: int64[1], their read position.
        tie_generators: their generator (typed list).
        tables: ``(fruit_q, ghost_q, ghost_table_of)`` as for :func:`train_kernel`.
        game: ``(probability, max_steps, rewards)``, ``rewards`` as
            :func:`soc_envs.kernels.pac_boy.rewards` gives them.

    Returns:
        ``(scores float64[E], stats int64[E, 4])`` of the E completed episodes, ``stats``
        holding length, fruits at the start, contacts and fruits eaten.
    """
    pacboy, ghosts, fruits, t = state
    fruit_q, ghost_q, ghost_table_of = tables
    probability, max_steps, rewards = game
    stream = (game_buffer, game_position, game_generators)
    ties = (tie_buffer, tie_position, tie_generators)
    scores, action = np.empty((1, _ACTIONS)), np.empty(1, dtype=np.int64)
    slots, contact = np.empty((1, _FRUITS), dtype=np.int64), np.empty((1, _GHOSTS), dtype=np.bool_)
    totals, stats = np.empty(steps + 1), np.zeros((steps + 1, 4), dtype=np.int64)
    episodes, score = 0, 0.0
    stats[0, 1] = _active_slots(fruits, 0, slots)
    for _ in range(steps):
        count = _active_slots(fruits, 0, slots)
        _q_sum(0, pacboy[0], ghosts, slots, count, fruit_q, ghost_q, ghost_table_of, scores)
        decide_all(scores, 0.0, ties, action)
        start = start_of(game_position, 0, _GHOSTS, game_buffer.shape[1])
        if start < 0:
            start = refill(game_buffer, game_position, game_generators, 0, _GHOSTS)
        eaten = step_game(0, action[0], pacboy, ghosts, fruits, t, contact, game_buffer[0, start : start + _GHOSTS])
        score += np.float64(flat_reward(eaten, contact, 0, rewards))
        stats[episodes, 0] += 1
        stats[episodes, 2] += contact[0, 0] + contact[0, 1]
        stats[episodes, 3] += eaten >= 0
        if not any_fruit(fruits, 0) or t[0] >= max_steps:
            totals[episodes], score = score, 0.0
            episodes += 1
            reset_game(0, state, probability, stream)
            stats[episodes, 1] = _active_slots(fruits, 0, slots)
    return totals[:episodes], stats[:episodes]
