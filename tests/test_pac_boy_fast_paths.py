"""The fast paths of Pac-Boy's stack equal the general code bit for bit (same values, same draws)."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from baselines.tabular.soc_pac_boy import SoCTabularPacBoy, _max_over_actions, _max_py
from baselines.tabular.updates import sequential_update
from soc_envs.aggregators import MajorityVote, argmax_random_ties, vote_counts
from soc_envs.core import pac_boy
from soc_envs.core.pac_boy import PacBoyConfig, PacBoyState
from soc_envs.core.rng import BatchUniforms


def _same(a, b):
    return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b, equal_nan=True)


def test_scalar_core_step_equals_the_batched_step():
    # a list of actions takes the general (numpy) path, an int64[1] array the B = 1 path
    rng = np.random.default_rng(0)
    config = PacBoyConfig(max_steps=50, fruit_reward=0.3, ghost_reward=-7.0)
    for trial in range(300):
        fruits = rng.random((1, 75)) < rng.uniform(0.01, 1)
        state = PacBoyState(rng.integers(0, 76, 1), rng.integers(0, 76, (1, 2)), fruits, rng.integers(0, 50, 1))
        a = int(rng.integers(-4, 4))
        u1 = BatchUniforms([np.random.default_rng(trial)], block=3)
        u2 = copy.deepcopy(u1)
        fast, slow = pac_boy.step(config, state, np.array([a]), u1), pac_boy.step(config, state, [a], u2)
        for name in ("eaten", "contact", "reward", "terminated", "truncated"):
            assert _same(getattr(fast, name), getattr(slow, name)), name
        for name in ("pacboy", "ghosts", "fruits", "t"):
            assert _same(getattr(fast.state, name), getattr(slow.state, name)), name
        assert np.array_equal(u1._position, u2._position) and np.array_equal(u1._buffer, u2._buffer)


def test_draw_one_reads_what_draw_reads():
    a = BatchUniforms([np.random.default_rng(1)], block=5)
    b = copy.deepcopy(a)
    for count in [1, 2, 3, 5, 2, 2, 4, 1, 5]:
        assert np.array_equal(np.array([a.draw_one(count)]), b.draw(count, np.arange(1)))
    assert np.array_equal(a._position, b._position)


@pytest.mark.parametrize("batch", [1, 3, 40])
def test_tie_breaking_paths_equal_the_one_hot_cumsum(batch):
    rng = np.random.default_rng(batch)
    for trial in range(100):
        scores = rng.integers(0, 3, (batch, 4)).astype(np.float64)
        scores[rng.random(scores.shape) < 0.05] = np.nan
        u1 = BatchUniforms([np.random.default_rng([trial, i]) for i in range(batch)], block=4)
        u2 = copy.deepcopy(u1)
        best = scores == scores.max(axis=1, keepdims=True)
        k = u2.choice(best.sum(axis=1))
        expected = np.argmax(best & (np.cumsum(best, axis=1) == (k + 1)[:, None]), axis=1)
        assert np.array_equal(argmax_random_ties(scores, u1), expected)
        assert np.array_equal(u1._position, u2._position)


def test_packed_vote_counts_equal_the_one_hot_sum():
    rng = np.random.default_rng(2)
    for _ in range(50):
        votes = rng.integers(0, 4, (int(rng.integers(1, 300)), 77))
        active = rng.random(votes.shape) < 0.5
        one_hot = (votes[:, :, None] == np.arange(4)) & active[:, :, None]
        assert _same(vote_counts(votes, active, 4), one_hot.sum(axis=1).astype(np.float64))
        assert _same(MajorityVote().scores(votes, active, 4), one_hot.sum(axis=1).astype(np.float64))


@pytest.mark.parametrize("lr", [1.0, 0.1, 0.7])
def test_sequential_update_fast_paths_equal_the_loop(lr):
    rng = np.random.default_rng(3)
    for _ in range(100):
        table = np.abs(rng.normal(size=300)) * (rng.random(300) < 0.7)
        index, target = rng.integers(0, 300, 500), np.abs(rng.normal(size=500)) * (rng.random(500) < 0.7)
        expected = table.copy()
        for i, t in zip(index, target, strict=True):
            expected[i] = (1.0 - lr) * expected[i] + lr * t  # exact for these: applied one by one
        sequential_update(table, index, target, lr)
        np.testing.assert_allclose(table, expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("batch", [1, 2, 64, 256])
def test_q_values_equal_the_einsum(batch):
    rng = np.random.default_rng(batch)
    learner = SoCTabularPacBoy(seed=0, share_ghost_table=False)
    for _ in range(20):
        learner.fruit_q[...] = rng.normal(size=learner.fruit_q.shape)
        learner.ghost_q[...] = rng.normal(size=learner.ghost_q.shape)
        fruits = rng.random((batch, 75)) < rng.random()
        state = PacBoyState(rng.integers(0, 76, batch), rng.integers(0, 76, (batch, 2)), fruits, np.zeros(batch, int))
        pac = state.pacboy
        fruit = np.einsum("bs,sba->ba", state.fruits, learner.fruit_q[:, pac])
        ghost = learner.ghost_q[learner.ghost_table_of, pac[:, None], state.ghosts].sum(axis=1)
        assert _same(learner.q_values(state), fruit + ghost)


def test_max_folds_equal_numpys_max():
    rng = np.random.default_rng(4)
    for shape in [(1, 4), (9, 4), (300, 2, 4)]:
        q = rng.choice([0.0, -0.0, 1.0, -1.0, np.nan], size=shape, p=[0.3, 0.3, 0.15, 0.15, 0.1])
        assert _same(_max_over_actions(q), q.max(axis=-1))
        assert np.array_equal(np.signbit(_max_over_actions(q)), np.signbit(q.max(axis=-1)))
        for row in q.reshape(-1, 4):
            expected = row.max()
            got = _max_py(row.tolist())
            same_value = got == expected and np.signbit(got) == np.signbit(expected)
            assert (np.isnan(expected) and np.isnan(got)) or same_value
