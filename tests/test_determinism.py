"""Seeded determinism over whole episodes, and batch equivalence of the cores."""

from __future__ import annotations

import catalogue
import numpy as np
import pytest
from gymnasium import spaces

from soc_envs.core import catch, pac_boy
from soc_envs.core.rng import BatchUniforms, generators_from_seeds

DETERMINISM = catalogue.params("determinism")  # every env, with and without aggregator exploration


def random_action(space: spaces.Space, rng: np.random.Generator):
    if isinstance(space, spaces.Discrete):
        return int(rng.integers(space.n))
    # few distinct values, so that the aggregators meet ties
    return rng.integers(-2, 3, size=space.shape).astype(np.float32)


def play(env, seed: int | None, action_seed: int, max_steps: int = 400) -> list:
    """Reset with ``seed`` and play one episode; every output, in order."""
    rng = np.random.default_rng(action_seed)
    record = [env.reset(seed=seed)]
    for _ in range(max_steps):
        if not env.agents:
            break
        actions = {a: random_action(env.action_space(a), rng) for a in env.agents}
        record.append(env.step(actions))
    assert not env.agents
    return record


def assert_same(a, b, where: str = "") -> None:
    """Exact equality of nested dicts / tuples / lists of arrays and scalars (dtypes included)."""
    assert type(a) is type(b), (where, type(a), type(b))
    if isinstance(a, dict):
        assert list(a) == list(b), where
        for k in a:
            assert_same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape, where
        assert np.array_equal(a, b), (where, a, b)
    else:
        assert a == b, (where, a, b)


def same(a, b) -> bool:
    try:
        assert_same(a, b)
    except AssertionError:
        return False
    return True


@pytest.mark.parametrize("config", DETERMINISM)
@pytest.mark.parametrize("seed", [0, 7, 123456789])
def test_same_seed_same_episode(config, seed):
    first = play(config.parallel_env(), seed, action_seed=seed + 1)
    second = play(config.parallel_env(), seed, action_seed=seed + 1)
    assert len(first) > 1
    assert_same(first, second)


@pytest.mark.parametrize("config", DETERMINISM)
def test_one_env_reseeded_repeats_itself(config):
    env = config.parallel_env()
    first = play(env, 42, action_seed=1)
    play(env, 5, action_seed=2)
    assert_same(first, play(env, 42, action_seed=1))


@pytest.mark.parametrize("config", DETERMINISM)
def test_unseeded_resets_continue_deterministically(config):
    def episodes(env) -> list:
        return [play(env, 11, action_seed=0), *(play(env, None, action_seed=k) for k in range(1, 4))]

    a, b = episodes(config.parallel_env()), episodes(config.parallel_env())
    assert_same(a, b)
    # the streams went on: later episodes do not all repeat the first reset
    assert not all(same(a[0][0], ep[0]) for ep in a[1:])


def test_different_seeds_give_different_pac_boy_episodes():
    first = play(catalogue.get("pac-boy").parallel_env(), 0, action_seed=0)
    for seed in (1, 2, 3):
        other = play(catalogue.get("pac-boy").parallel_env(), seed, action_seed=0)
        assert set(first[0][0]) != set(other[0][0])  # different fruit, so different live agents
        assert not same(first, other)


def test_different_seeds_give_different_catch_episodes():
    starts = set()
    for seed in range(20):
        env = catalogue.get("catch-24").parallel_env()
        observations, _ = env.reset(seed=seed)
        starts.add(int(np.argmax(observations["high_0"][0, 0])))  # the ball's column
    assert len(starts) > 5


def test_aggregator_stream_does_not_shift_the_game():
    """With the same seed the ghosts walk the same way whatever the aggregator does."""

    def ghosts(env, action_seed: int) -> list:
        rng = np.random.default_rng(action_seed)
        env.reset(seed=99)
        path = [env.state_arrays.ghosts.copy()]
        for _ in range(60):
            if not env.agents:
                break
            env.step({a: random_action(env.action_space(a), rng) for a in env.agents})
            path.append(env.state_arrays.ghosts.copy())
        return path

    plain = ghosts(catalogue.get("pac-boy").parallel_env(), 0)
    noisy = ghosts(catalogue.get("pac-boy-vote-epsilon").parallel_env(), 1)
    n = min(len(plain), len(noisy))
    assert n > 5
    for x, y in zip(plain[:n], noisy[:n], strict=True):
        np.testing.assert_array_equal(x, y)


def test_envs_are_their_cores_at_batch_size_one():
    for seed in (0, 3):
        env = catalogue.get("pac-boy-vote-epsilon").parallel_env()
        env.reset(seed=seed)
        u = BatchUniforms(generators_from_seeds([seed]))
        s = pac_boy.reset(env.config, u)
        rng = np.random.default_rng(seed)
        while env.agents:
            env_state = env.state_arrays
            for name in ("pacboy", "ghosts", "fruits", "t"):
                np.testing.assert_array_equal(getattr(env_state, name), getattr(s, name))
            _, _, _, _, infos = env.step({a: int(rng.integers(4)) for a in env.agents})
            flat = next(iter(infos.values()))["flat_action"]
            s = pac_boy.step(env.config, s, np.array([flat]), u).state
        np.testing.assert_array_equal(env.state_arrays.fruits, s.fruits)

        cenv = catalogue.get("catch-30-bbox9").parallel_env()
        cenv.reset(seed=seed)
        cs = catch.reset(cenv.config, BatchUniforms(generators_from_seeds([seed])))
        for name in ("ball_x", "ball_y", "paddle_x", "t"):
            np.testing.assert_array_equal(getattr(cenv.state_arrays.game, name), getattr(cs, name))


# -- batch equivalence of the cores ---------------------------------------------------------


def rows_to_reset(done: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The finished rows, plus now and then a few unfinished ones (a vector env's forced reset)."""
    extra = rng.random(done.shape[0]) < 0.02
    return np.flatnonzero(done | extra)


def assert_rows_equal(batch_state, singles: list, names: tuple[str, ...]) -> None:
    for b, single in enumerate(singles):
        for name in names:
            np.testing.assert_array_equal(
                getattr(batch_state, name)[b], getattr(single, name)[0], err_msg=f"{name}[{b}]"
            )


@pytest.mark.parametrize("size", [5, 24])
def test_catch_batch_equals_single_runs(size):
    config = catch.CatchConfig(size=size, bbox=min(size, 15), max_steps=17)
    seeds = [3, 1, 4, 1, 5, 9, 2, 6]  # a repeated seed too
    batch = len(seeds)
    names = ("ball_x", "ball_y", "paddle_x", "t")
    rng = np.random.default_rng(size)
    batch_u = BatchUniforms(generators_from_seeds(seeds))
    single_u = [BatchUniforms(generators_from_seeds([s])) for s in seeds]
    state = catch.reset(config, batch_u)
    singles = [catch.reset(config, u) for u in single_u]
    resets = 0
    for _ in range(400):
        assert_rows_equal(state, singles, names)
        acts = rng.integers(0, 3, size=batch)
        out = catch.step(config, state, acts)
        outs = [catch.step(config, s, acts[b : b + 1]) for b, s in enumerate(singles)]
        for b, o in enumerate(outs):
            assert out.reward[b] == o.reward[0]
            assert out.terminated[b] == o.terminated[0] and out.truncated[b] == o.truncated[0]
        state, singles = out.state, [o.state for o in outs]
        rows = rows_to_reset(out.terminated | out.truncated, rng)
        catch.reset_rows(config, state, batch_u, rows)
        for b in rows:
            singles[b] = catch.reset(config, single_u[b])
        resets += rows.size
    assert_rows_equal(state, singles, names)
    assert resets > 8 * 400 // size


def test_pac_boy_batch_equals_single_runs():
    # little fruit and short episodes, so that rows both terminate and truncate
    config = pac_boy.PacBoyConfig(fruit_probability=0.01, max_steps=100)
    seeds = [10, 11, 12, 13, 14, 15, 10]
    batch = len(seeds)
    names = ("pacboy", "ghosts", "fruits", "t")
    rng = np.random.default_rng(0)
    batch_u = BatchUniforms(generators_from_seeds(seeds))
    single_u = [BatchUniforms(generators_from_seeds([s])) for s in seeds]
    state = pac_boy.reset(config, batch_u)
    singles = [pac_boy.reset(config, u) for u in single_u]
    terminations = truncations = resets = 0
    for _ in range(600):
        assert_rows_equal(state, singles, names)
        acts = rng.integers(0, 4, size=batch)
        out = pac_boy.step(config, state, acts, batch_u)
        outs = [pac_boy.step(config, s, acts[b : b + 1], single_u[b]) for b, s in enumerate(singles)]
        for b, o in enumerate(outs):
            assert out.reward[b] == o.reward[0] and out.eaten[b] == o.eaten[0]
            np.testing.assert_array_equal(out.contact[b], o.contact[0])
            assert out.terminated[b] == o.terminated[0] and out.truncated[b] == o.truncated[0]
        state, singles = out.state, [o.state for o in outs]
        terminations += int(out.terminated.sum())
        truncations += int(out.truncated.sum())
        rows = rows_to_reset(out.terminated | out.truncated, rng)
        pac_boy.reset_rows(config, state, batch_u, rows)
        for b in rows:
            singles[b] = pac_boy.reset(config, single_u[b])
        resets += rows.size
    assert_rows_equal(state, singles, names)
    assert terminations > 0 and truncations > 0 and resets > terminations + truncations


def test_batch_uniforms_rows_are_independent():
    """What a row reads depends only on its own generator, however the others are read."""
    seeds = [0, 1, 2]
    together = BatchUniforms(generators_from_seeds(seeds), block=7)
    alone = BatchUniforms(generators_from_seeds([1]), block=7)
    rng = np.random.default_rng(0)
    mine, theirs = [], []
    for _ in range(50):
        count = int(rng.integers(1, 8))
        rows = np.array([1]) if rng.random() < 0.5 else np.array([0, 1, 2])
        if rng.random() < 0.3:
            together.draw(int(rng.integers(1, 8)), np.array([0, 2]))  # the other rows only
        mine.append(together.draw(count, rows)[list(rows).index(1)])
        theirs.append(alone.draw(count)[0])
    for x, y in zip(mine, theirs, strict=True):
        np.testing.assert_array_equal(x, y)
