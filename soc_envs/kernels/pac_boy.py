"""Pac-Boy kernels (numba): a whole :class:`soc_envs.vector.PacBoyVectorEnv` step in a few compiled loops.

The reference is the numpy code of :mod:`soc_envs.core.pac_boy`,
:mod:`soc_envs.core.pac_boy_soc`, :mod:`soc_envs.aggregators` and
:class:`soc_envs.vector.PacBoyVectorEnv`; these loops redo it env by env with the same
float operations in the same order, and read the same uniforms:

- **Random streams.** A :class:`soc_envs.core.rng.BatchUniforms` is passed as its
  ``_buffer`` (float64[B, block]), ``_position`` (int64[B]) and its generators (a
  ``numba.typed.List``, see :func:`soc_envs.kernels.streams.stream`). A draw
  (:func:`~soc_envs.kernels.streams.start_of`, then :func:`~soc_envs.kernels.streams.refill`
  when the row ran out) refills a row exactly when ``BatchUniforms.draw`` would
  (``position > block - count``), by calling that row's own ``Generator.random(block)``
  from the compiled code, which runs numpy's own C function on the generator's state:
  same values, same generator state afterwards (numba's ``Generator`` support). Each env owns
  its rows of every stream, so doing env by env what numpy does phase by phase (all
  ties, then all explorations, then all ghosts...) reads every row in the same order.
- **Ties** (:func:`argmax_random_tie`): one uniform per env, the k-th best action with
  ``k = min(int(u * count), count - 1)``; a NaN score makes nothing best and gives 0, as
  in :func:`soc_envs.aggregators.argmax_random_ties`.

Import this module only once the backend resolved to ``"numba"`` (it imports numba).
"""

from __future__ import annotations

import numpy as np

from soc_envs.core import pac_boy_maze as maze
from soc_envs.core.pac_boy import PacBoyConfig, PacBoyState
from soc_envs.kernels import jit
from soc_envs.kernels.streams import refill, start_of

# the maze tables, frozen into the compiled code as constants
_MOVE = maze.MOVE
_NEIGHBOURS = maze.NEIGHBOURS
_NEIGHBOUR_COUNT = maze.NEIGHBOUR_COUNT
_FRUIT_OF_CELL = maze.FRUIT_OF_CELL
_GHOST_STARTS = maze.GHOST_STARTS
_PACBOY_START = maze.PACBOY_START
_FRUITS = maze.NUM_FRUITS
_GHOSTS = maze.NUM_GHOSTS
_AGENTS = maze.NUM_FRUITS + maze.NUM_GHOSTS
_CELLS = maze.NUM_CELLS
_ACTIONS = maze.NUM_ACTIONS

_EXACT_INT = 2**53
"""Integer rewards below this are exact as float64 (numpy's int64 sums then round like ours)."""


# -- Python-side plumbing -------------------------------------------------------------------------
def rewards(config: PacBoyConfig) -> tuple[float, float, float, float] | None:
    """``(fruit_reward, ghost_reward, fruit_zero, ghost_zero)`` as the kernels take them; None if unusual.

    numpy multiplies a reward by a bool (fruit eaten, ghost in contact): a float reward
    gives ``reward * 0.0`` when the bool is False (-0.0 for a negative reward), an int
    reward an int 0 (+0.0 once rounded). The "zeros" are those products; an int reward
    is exact in float64 below 2**53, where numpy's int sums round to float32 as ours do.
    Other number types (``np.float32``, ``Fraction``...) return None (the numpy path), and
    so does a ``max_steps`` that is not an int.
    """
    out = []
    for value in (config.fruit_reward, config.ghost_reward):
        if isinstance(value, bool) or not isinstance(value, (float, int)):
            return None
        if isinstance(value, int) and abs(value) >= _EXACT_INT:
            return None
        out.append(float(value))
    for value in (config.fruit_reward, config.ghost_reward):
        out.append(0.0 if isinstance(value, int) else value * 0.0)
    if not isinstance(config.max_steps, (int, np.integer)):
        return None
    return out[0], out[1], out[2], out[3]


def plain_state(state: PacBoyState, batch: int) -> bool:
    """Whether ``state`` holds the C-contiguous int64 / bool arrays of ``batch`` games the cores make."""
    arrays = ((state.pacboy, np.int64, (batch,)), (state.ghosts, np.int64, (batch, _GHOSTS)))
    arrays += ((state.fruits, np.bool_, (batch, _FRUITS)), (state.t, np.int64, (batch,)))
    return all(
        type(a) is np.ndarray and a.dtype == dtype and a.shape == shape and a.flags.c_contiguous
        for a, dtype, shape in arrays
    )


# -- shared compiled helpers ----------------------------------------------------------------------
@jit
def argmax_random_tie(scores, u):
    """Index of a maximum of ``scores`` (float64[A]), the ``min(int(u * count), count - 1)``-th of the ties.

    A NaN anywhere makes nothing equal to numpy's (NaN) maximum: the action is 0.
    """
    top = scores[0]
    for a in range(scores.shape[0]):
        value = scores[a]
        if value != value:
            return 0
        if value > top:
            top = value
    count = 0
    for a in range(scores.shape[0]):
        count += scores[a] == top
    k = min(int(u * count), count - 1)
    for a in range(scores.shape[0]):
        if scores[a] == top:
            if k == 0:
                return a
            k -= 1
    return 0


@jit
def decide_all(scores, epsilon, stream, flat):
    """``Aggregator.decide`` into ``flat`` from ``scores``.

    Per env, the random-tie argmax (1 uniform), then, when ``epsilon != 0``, epsilon-greedy
    (2 more: ``u0 < epsilon`` gives the random action ``min(int(u1 * A), A - 1)``).

    Args:
        scores: float64[B, A].
        epsilon: the exploration rate.
        stream: ``(buffer, position, generators)`` of the aggregator's uniforms (:func:`stream`).
        flat: int64[B], written.
    """
    buffer, position, generators = stream
    block, num_actions = buffer.shape[1], scores.shape[1]
    for b in range(scores.shape[0]):
        start = start_of(position, b, 1, block)
        if start < 0:
            start = refill(buffer, position, generators, b, 1)
        action = argmax_random_tie(scores[b], buffer[b, start])
        if epsilon != 0.0:
            start = start_of(position, b, 2, block)
            if start < 0:
                start = refill(buffer, position, generators, b, 2)
            if buffer[b, start] < epsilon:
                action = min(int(buffer[b, start + 1] * num_actions), num_actions - 1)
        flat[b] = action


@jit
def draw_fruits(row, fruits, uniforms, probability):
    """One fruit draw of ``pac_boy.reset``: ``fruits[row] = uniforms < probability`` (float64[75]); any fruit?"""
    any_fruit = False
    for s in range(_FRUITS):
        fruit = uniforms[s] < probability
        fruits[row, s] = fruit
        any_fruit |= fruit
    return any_fruit


@jit
def reset_game(row, state, probability, stream):
    """``pac_boy.reset_rows`` for game ``row`` of ``state`` (pacboy, ghosts, fruits, t): 75 uniforms a fruit draw.

    Draws again while no fruit came; ``stream`` is the game's ``(buffer, position, generators)``.
    """
    pacboy, ghosts, fruits, t = state
    buffer, position, generators = stream
    pacboy[row] = _PACBOY_START
    for g in range(_GHOSTS):
        ghosts[row, g] = _GHOST_STARTS[g]
    t[row] = 0
    block = buffer.shape[1]
    while True:
        start = start_of(position, row, _FRUITS, block)
        if start < 0:
            start = refill(buffer, position, generators, row, _FRUITS)
        if draw_fruits(row, fruits, buffer[row, start : start + _FRUITS], probability):
            return


@jit
def step_game(row, action, pacboy, ghosts, fruits, t, contact, uniforms):
    """``pac_boy.step`` for one game, in place, from its 2 ghost uniforms ``uniforms`` (float64[2]).

    Writes the ghosts' contacts into ``contact[row]`` (bool[2]); returns the fruit slot
    eaten (-1 if none).
    """
    old = pacboy[row]
    new = _MOVE[old, action]
    for g in range(_GHOSTS):
        ghost = ghosts[row, g]
        count = _NEIGHBOUR_COUNT[ghost]
        moved = _NEIGHBOURS[ghost, min(int(uniforms[g] * count), count - 1)]
        ghosts[row, g] = moved
        contact[row, g] = moved == new or (moved == old and ghost == new)
    pacboy[row] = new
    t[row] += 1
    slot = _FRUIT_OF_CELL[new]
    if slot >= 0 and fruits[row, slot]:
        fruits[row, slot] = False
        return slot
    return -1


@jit
def flat_reward(eaten, contact, row, rewards):
    """The flat reward as ``pac_boy.step`` computes it (``rewards`` as :func:`rewards` gives), rounded to float32.

    ``reward * 1.0`` is ``reward`` and ``reward * 2.0`` exact, so only the zero products
    need numpy's own value.
    """
    fruit_reward, ghost_reward, fruit_zero, ghost_zero = rewards
    count = 0
    for g in range(_GHOSTS):
        count += contact[row, g]
    ghost = ghost_reward * float(count) if count else ghost_zero
    return np.float32((fruit_reward if eaten >= 0 else fruit_zero) + ghost)


@jit
def any_fruit(fruits, row):
    """Whether game ``row`` has a fruit left."""
    for s in range(_FRUITS):
        if fruits[row, s]:
            return True
    return False


# -- PacBoyVectorEnv ------------------------------------------------------------------------------
@jit
def _count_votes(votes, active, counts):
    """Per env, the active agents' votes per action into ``counts`` (float64[B, 4]); False if one is illegal."""
    for b in range(votes.shape[0]):
        # each vote adds 256**vote: the four counts (< 256) in the bytes of one integer
        packed = np.int64(0)
        bad = np.int64(0)
        for k in range(votes.shape[1]):
            vote = votes[b, k]
            live = np.int64(active[b, k])
            bad |= live & ((vote < 0) | (vote >= _ACTIONS))
            packed += live << (8 * (vote & 3))
        if bad:
            return False
        for a in range(_ACTIONS):
            counts[b, a] = float((packed >> (8 * a)) & 255)
    return True


@jit
def majority_vote_kernel(votes, active, epsilon, buffer, position, generators, flat):
    """``MajorityVote.decide(scores(votes, active))`` into ``flat`` (int64[B]).

    Args:
        votes: int64[B, 77]; only active agents' votes count and must be in [0, 4).
        active: bool[B, 77].
        epsilon: the aggregator's epsilon.
        buffer: float64[B, block], the aggregator's uniforms (:func:`stream`).
        position: int64[B], their read positions.
        generators: their generators (typed list).
        flat: int64[B], written.

    Returns:
        False (and nothing drawn or written) if an active vote is illegal.
    """
    counts = np.empty((votes.shape[0], _ACTIONS))
    if not _count_votes(votes, active, counts):
        return False
    decide_all(counts, epsilon, (buffer, position, generators), flat)
    return True


@jit
def sum_q_kernel(q, active, epsilon, buffer, position, generators, flat):
    """``SumQ.decide(scores(q, active))`` into ``flat`` (int64[B]), after ``_array``'s finiteness check.

    Args:
        q: float32 or float64 [B, 77, 4] Q-values; rounded to float32 first, as
            ``PacBoyVectorEnv._array`` does, then summed in float64 over the active agents
            in agent order, from the first agent's (masked) value, as numpy's ``sum(axis=1)``.
        active: bool[B, 77].
        epsilon: the aggregator's epsilon.
        buffer: float64[B, block], the aggregator's uniforms (:func:`stream`).
        position: int64[B], their read positions.
        generators: their generators (typed list).
        flat: int64[B], written.

    Returns:
        False (and nothing drawn or written) if a value is not finite.
    """
    for b in range(q.shape[0]):
        for k in range(q.shape[1]):
            for a in range(q.shape[2]):
                if not np.isfinite(q[b, k, a]):
                    return False
    scores = np.empty((q.shape[0], _ACTIONS))
    for b in range(q.shape[0]):
        for a in range(_ACTIONS):
            scores[b, a] = np.float64(np.float32(q[b, 0, a])) if active[b, 0] else 0.0
        for k in range(1, q.shape[1]):
            live = active[b, k]
            for a in range(_ACTIONS):
                scores[b, a] += np.float64(np.float32(q[b, k, a])) if live else 0.0
    decide_all(scores, epsilon, (buffer, position, generators), flat)
    return True


@jit
def _observe_row(row, pacboy, ghosts, fruits, observations, active):
    """Row ``row`` of ``PacBoyVectorEnv._observe`` and of the active mask (ghost agents always active)."""
    pac = pacboy[row]
    for k in range(_FRUITS):
        observations[row, k] = pac
        active[row, k] = fruits[row, k]
    for g in range(_GHOSTS):
        observations[row, _FRUITS + g] = pac * _CELLS + ghosts[row, g]
        active[row, _FRUITS + g] = True


@jit
def vector_step_kernel(flat, state, probability, max_steps, rewards, buffer, position, generators):
    """The game part of ``PacBoyVectorEnv.step`` for the flat actions ``flat``, state updated in place.

    Args:
        flat: int64[B] flat actions.
        state: ``(pacboy int64[B], ghosts int64[B, 2], fruits bool[B, 75], t int64[B])``,
            overwritten with the next state, finished games already reset.
        probability: the config's ``fruit_probability``.
        max_steps: the config's truncation.
        rewards: the config's rewards, as :func:`rewards` gives them.
        buffer: float64[B, block], the game's uniforms (:func:`stream`).
        position: int64[B], their read positions.
        generators: their generators (typed list).

    Returns:
        ``(observations int64[B, 77], rewards float32[B, 77], terminated bool[B],
        truncated bool[B], flat_reward float32[B], active bool[B, 77], final_observation
        int64[B, 77], final_active bool[B, 77], done)``; the final arrays (the step's
        observations before the resets) are written only when ``done``, the number of
        games that ended, is > 0. ``done`` is -1 (nothing read or written) if an action is
        not in [0, 4).
    """
    pacboy, ghosts, fruits, t = state
    stream = (buffer, position, generators)
    batch = flat.shape[0]
    observations = np.empty((batch, _AGENTS), dtype=np.int64)
    agent_rewards = np.zeros((batch, _AGENTS), dtype=np.float32)
    terminated = np.zeros(batch, dtype=np.bool_)
    truncated = np.zeros(batch, dtype=np.bool_)
    flat_rewards = np.empty(batch, dtype=np.float32)
    active = np.empty((batch, _AGENTS), dtype=np.bool_)
    for b in range(batch):
        if flat[b] < 0 or flat[b] >= _ACTIONS:
            return observations, agent_rewards, terminated, truncated, flat_rewards, active, observations, active, -1
    contact = np.empty((batch, _GHOSTS), dtype=np.bool_)
    done = 0
    block = buffer.shape[1]
    for b in range(batch):
        start = start_of(position, b, _GHOSTS, block)
        if start < 0:
            start = refill(buffer, position, generators, b, _GHOSTS)
        eaten = step_game(b, flat[b], pacboy, ghosts, fruits, t, contact, buffer[b, start : start + _GHOSTS])
        if eaten >= 0:
            agent_rewards[b, eaten] = np.float32(rewards[0])
        for g in range(_GHOSTS):
            agent_rewards[b, _FRUITS + g] = np.float32(rewards[1] if contact[b, g] else rewards[3])
        flat_rewards[b] = flat_reward(eaten, contact, b, rewards)
        terminated[b] = not any_fruit(fruits, b)
        truncated[b] = not terminated[b] and t[b] >= max_steps
        done += terminated[b] or truncated[b]
    final_observations = np.empty((batch if done else 0, _AGENTS), dtype=np.int64)
    final_active = np.empty((batch if done else 0, _AGENTS), dtype=np.bool_)
    for b in range(batch):
        _observe_row(b, pacboy, ghosts, fruits, observations, active)
        if done:
            final_observations[b] = observations[b]
            final_active[b] = active[b]
            if terminated[b] or truncated[b]:
                reset_game(b, state, probability, stream)
                _observe_row(b, pacboy, ghosts, fruits, observations, active)
    return (
        observations,
        agent_rewards,
        terminated,
        truncated,
        flat_rewards,
        active,
        final_observations,
        final_active,
        done,
    )
