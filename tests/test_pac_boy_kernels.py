"""The numba backend of Pac-Boy (vector env, SoC tabular learner) equals the numpy one bit for bit.

Same seed, both backends: the same observations, rewards, flags, infos, Q tables and
random streams (buffers, read positions, generator states), over many episodes with
auto-resets, truncations and terminations; the same errors, raised before anything moved.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from bitwise import assert_same as _assert_same

from baselines.tabular.soc_pac_boy import SoCTabularPacBoy
from baselines.tabular.updates import sequential_update
from soc_envs import kernels
from soc_envs.aggregators import MajorityVote, MaxQ, RankVote, SumQ
from soc_envs.core.rng import BatchUniforms
from soc_envs.vector import PacBoyVectorEnv


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal bit for bit, NaNs aside (any NaN matches any NaN: numpy does not promise their payload)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    nan = np.isnan(a)
    return bool((nan == np.isnan(b)).all()) and a[~nan].tobytes() == b[~nan].tobytes()


def _assert_same_streams(a: BatchUniforms, b: BatchUniforms) -> None:
    assert np.array_equal(a._buffer, b._buffer) and np.array_equal(a._position, b._position)
    for g, h in zip(a.generators, b.generators, strict=True):
        assert g.bit_generator.state == h.bit_generator.state


# -- backend names ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "make", [lambda backend: PacBoyVectorEnv(2, backend=backend), lambda backend: SoCTabularPacBoy(0, backend=backend)]
)
def test_backend_names_are_checked(make, monkeypatch):
    monkeypatch.delenv(kernels.ENV_VAR, raising=False)
    with pytest.raises(TypeError):
        make(None)
    with pytest.raises(TypeError):
        make(1)
    with pytest.raises(ValueError, match="unknown backend"):
        make("fast")
    assert make("numpy").backend == "numpy"
    assert make("auto").backend == ("numba" if kernels.numba_available() else "numpy")
    monkeypatch.setenv(kernels.ENV_VAR, "numpy")
    assert make("auto").backend == "numpy"
    monkeypatch.setenv(kernels.ENV_VAR, "cuda")
    with pytest.raises(ValueError, match=kernels.ENV_VAR):
        make("auto")
    monkeypatch.delenv(kernels.ENV_VAR)
    monkeypatch.setattr(kernels, "numba_available", lambda: False)
    assert make("auto").backend == "numpy"
    with pytest.raises(ValueError, match="needs numba"):
        make("numba")


def test_importing_and_the_numpy_backend_do_not_import_numba():
    code = (
        "import sys, numpy as np\n"
        "import soc_envs, soc_envs.vector, baselines.tabular.soc_pac_boy\n"
        "env = soc_envs.vector.PacBoyVectorEnv(2, backend='numpy'); env.reset(seed=0)\n"
        "env.step(np.zeros((2, 77), dtype=np.int64))\n"
        "learner = baselines.tabular.soc_pac_boy.SoCTabularPacBoy(0, backend='numpy')\n"
        "learner.train(5), learner.evaluate(5)\n"
        "assert 'numba' not in sys.modules, 'numba imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


# -- PacBoyVectorEnv ----------------------------------------------------------------------------
def _env_pair(num_envs: int, **kwargs) -> tuple[PacBoyVectorEnv, PacBoyVectorEnv]:
    pytest.importorskip("numba")
    return PacBoyVectorEnv(num_envs, backend="numpy", **kwargs), PacBoyVectorEnv(num_envs, backend="numba", **kwargs)


def _actions(rng: np.random.Generator, kind: str, num_envs: int) -> np.ndarray:
    if kind == "vote":
        return rng.integers(0, 4, (num_envs, 77))
    # few distinct values: ties between actions are common
    return rng.integers(-2, 3, (num_envs, 77, 4)).astype(np.float32) * np.float32(0.7)


def _play(pair, rng, kind, steps) -> None:
    for t in range(steps):
        actions = _actions(rng, kind, pair[0].num_envs)
        _assert_same(pair[0].step(actions), pair[1].step(actions), f"step {t}")
    _assert_same_streams(pair[0]._uniforms, pair[1]._uniforms)
    _assert_same_streams(pair[0]._aggregator_uniforms, pair[1]._aggregator_uniforms)


@pytest.mark.parametrize("num_envs", [1, 3, 20])
@pytest.mark.parametrize("kind", ["vote", "q_values"])
@pytest.mark.parametrize("epsilon", [0.0, 0.3])
def test_vector_env_numba_equals_numpy(num_envs, kind, epsilon):
    aggregator = MajorityVote(epsilon=epsilon) if kind == "vote" else SumQ(epsilon=epsilon)
    for seed, config in ((0, {}), (7, {"max_cycles": 6, "fruit_probability": 0.03}), (3, {"max_cycles": 40})):
        pair = _env_pair(num_envs, aggregator=aggregator, **config)
        _assert_same(pair[0].reset(seed=seed), pair[1].reset(seed=seed), "reset")
        _play(pair, np.random.default_rng(seed), kind, 150)
        # an unseeded reset continues the streams; a list of seeds reseeds every game
        _assert_same(pair[0].reset(), pair[1].reset(), "reset()")
        _play(pair, np.random.default_rng(seed + 1), kind, 30)
        seeds = list(range(seed, seed + num_envs))
        _assert_same(pair[0].reset(seed=seeds), pair[1].reset(seed=seeds), "reset(seeds)")
        _play(pair, np.random.default_rng(seed + 2), kind, 30)


@pytest.mark.parametrize("aggregator", [MaxQ(epsilon=0.2), RankVote()])
def test_vector_env_other_aggregators_use_the_kernel_game_step(aggregator):
    pair = _env_pair(5, aggregator=aggregator, max_cycles=9, fruit_probability=0.05, ghost_reward=-3, fruit_reward=2)
    _assert_same(pair[0].reset(seed=4), pair[1].reset(seed=4))
    _play(pair, np.random.default_rng(4), "q_values", 120)


def test_vector_env_unusual_actions_take_the_numpy_path_with_the_same_results():
    pair = _env_pair(4, max_cycles=12, fruit_probability=0.1)
    _assert_same(pair[0].reset(seed=9), pair[1].reset(seed=9))
    rng = np.random.default_rng(9)
    for t in range(60):
        votes = rng.integers(0, 4, (4, 77))
        votes[~pair[0]._active] = 9  # inactive agents' entries are ignored, even illegal ones
        variants = [votes, votes.astype(np.int32), votes.astype(np.uint8), votes.tolist(), np.asfortranarray(votes)]
        actions = variants[t % len(variants)]
        _assert_same(pair[0].step(actions), pair[1].step(actions), f"step {t}")
    _assert_same_streams(pair[0]._aggregator_uniforms, pair[1]._aggregator_uniforms)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # numpy's overflow to inf and inf - inf, on purpose
def test_vector_env_q_values_beyond_float32_round_alike():
    # finite float64 values that round to +-inf in float32 (the env's dtype): inf, and inf - inf = NaN sums
    pair = _env_pair(6, aggregator=SumQ(epsilon=0.1), max_cycles=10)
    _assert_same(pair[0].reset(seed=6), pair[1].reset(seed=6))
    rng = np.random.default_rng(6)
    for t in range(80):
        q = rng.integers(-2, 3, (6, 77, 4)).astype(np.float64)
        q[rng.random(q.shape) < 0.01] = 1e39
        q[rng.random(q.shape) < 0.01] = -1e39
        _assert_same(pair[0].step(q), pair[1].step(q), f"step {t}")
    _assert_same_streams(pair[0]._aggregator_uniforms, pair[1]._aggregator_uniforms)


@pytest.mark.parametrize("kind", ["vote", "q_values"])
def test_vector_env_bad_actions_raise_the_same_errors_before_anything_moves(kind):
    aggregator = MajorityVote(epsilon=0.5) if kind == "vote" else SumQ(epsilon=0.5)
    pair = _env_pair(3, aggregator=aggregator)
    _assert_same(pair[0].reset(seed=1), pair[1].reset(seed=1))
    good = _actions(np.random.default_rng(1), kind, 3)
    bad = []
    if kind == "vote":
        for value in (4, -1):
            votes = good.copy()
            votes[1, 76] = value  # a ghost agent: always active
            bad.append(votes)
        bad += [good[:2], good.astype(np.float64)]
    else:
        for value in (np.inf, np.nan):
            q = good.astype(np.float64)
            q[2, 75, 1] = value
            bad.append(q)
        bad += [good[:, :5], good.astype(bool).astype(object)]
    for actions in bad:
        errors = []
        for env in pair:
            before = (env._uniforms._position.copy(), env._aggregator_uniforms._position.copy(), env._state.copy())
            with pytest.raises((ValueError, TypeError)) as info:
                env.step(actions)
            errors.append((type(info.value), str(info.value)))
            assert np.array_equal(before[0], env._uniforms._position)
            assert np.array_equal(before[1], env._aggregator_uniforms._position)
            assert np.array_equal(before[2].fruits, env._state.fruits) and np.array_equal(before[2].t, env._state.t)
        assert errors[0] == errors[1]
    _play(pair, np.random.default_rng(2), kind, 20)  # and both go on alike


# -- SoCTabularPacBoy ---------------------------------------------------------------------------
def _learner_pair(num_envs: int, **kwargs) -> tuple[SoCTabularPacBoy, SoCTabularPacBoy]:
    pytest.importorskip("numba")
    return tuple(SoCTabularPacBoy(num_envs=num_envs, backend=b, **kwargs) for b in ("numpy", "numba"))


def _assert_same_learners(a: SoCTabularPacBoy, b: SoCTabularPacBoy) -> None:
    _assert_same((a.fruit_q, a.ghost_q), (b.fruit_q, b.ghost_q), "tables")
    _assert_same_streams(a._train.uniforms, b._train.uniforms)
    _assert_same_streams(a._explore, b._explore)
    for name in ("pacboy", "ghosts", "fruits", "t"):
        _assert_same(getattr(a._train.state, name), getattr(b._train.state, name), name)
    assert a.env_steps == b.env_steps


@pytest.mark.parametrize("num_envs", [1, 6])
@pytest.mark.parametrize("share", [True, False])
@pytest.mark.parametrize("epsilon", [0.0, 0.1])
def test_soc_tabular_numba_equals_numpy(num_envs, share, epsilon):
    configs = (
        {"seed": 0},
        {"seed": 5, "max_steps": 7, "fruit_probability": 0.03},
        {"seed": 2, "fruit_lr": 0.5, "ghost_lr": 1.0, "gamma": 0.9, "max_steps": 60},
    )
    for config in configs:
        pair = _learner_pair(num_envs, share_ghost_table=share, epsilon=epsilon, **config)
        for chunk in (1, 300, 37, 0):
            for learner in pair:
                learner.train(chunk * num_envs)
            _assert_same_learners(*pair)
        results = [learner.evaluate(200) for learner in pair]
        assert repr(results[0]) == repr(results[1])  # repr: NaN (no episode ended) equals NaN
        for learner in pair:
            learner.train(50 * num_envs)
        _assert_same_learners(*pair)


def test_soc_tabular_evaluation_numba_equals_numpy():
    for config in ({"max_steps": 15}, {"fruit_probability": 0.02, "max_steps": 40}, {}):
        pair = _learner_pair(2, seed=4, **config)
        for steps in (0, 1, 700, 300):
            results = [learner.evaluate(steps) for learner in pair]
            assert repr(results[0]) == repr(results[1]), steps  # repr: NaN (no episode ended) equals NaN
            for learner in pair:
                learner.train(2 * 400)
        _assert_same_learners(*pair)
        assert pair[0].eval_phase == pair[1].eval_phase == 4


def test_soc_tabular_many_envs_repeat_entries_many_times():
    # 64 games starting alike: the same table entries are hit by dozens of updates per step
    for config in ({}, {"fruit_lr": 0.8, "ghost_lr": 0.3}, {"fruit_lr": 1.0, "ghost_lr": 1.0, "epsilon": 0.5}):
        pair = _learner_pair(64, seed=1, max_steps=30, **config)
        for learner in pair:
            learner.train(64 * 80)
        _assert_same_learners(*pair)


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")  # inf * 0 in numpy's closed form, on purpose
def test_soc_tabular_unusual_tables_give_the_same_results():
    pair = _learner_pair(4, seed=3, max_steps=20)
    rng = np.random.default_rng(3)
    fruit_q = rng.choice([0.0, -0.0, 1.0, 0.5, -2.0, np.inf], size=pair[0].fruit_q.shape)
    ghost_q = rng.choice([0.0, -0.0, -10.0, -1e300, 3.0], size=pair[0].ghost_q.shape)
    for learner in pair:
        learner.fruit_q[...], learner.ghost_q[...] = fruit_q, ghost_q
        learner.train(4 * 200)
    _assert_same_learners(*pair)


def test_soc_tabular_save_load_continues_across_backends(tmp_path):
    pair = _learner_pair(3, seed=8, max_steps=25, share_ghost_table=False)
    for learner in pair:
        learner.train(3 * 100)
    pair[0].save(tmp_path / "numpy.ckpt")
    pair[1].save(tmp_path / "numba.ckpt")
    # each checkpoint continues on the other backend, and on its own
    loaded = [
        SoCTabularPacBoy.load(tmp_path / "numba.ckpt", backend="numpy"),
        SoCTabularPacBoy.load(tmp_path / "numpy.ckpt", backend="numba"),
        SoCTabularPacBoy.load(tmp_path / "numba.ckpt"),
    ]
    assert [learner.backend for learner in loaded[:2]] == ["numpy", "numba"]
    for learner in (*pair, *loaded):
        learner.train(3 * 150)
    for learner in (pair[1], *loaded):
        _assert_same_learners(pair[0], learner)
    with pytest.raises(ValueError, match="unknown backend"):
        SoCTabularPacBoy.load(tmp_path / "numpy.ckpt", backend="gpu")


def test_soc_tabular_bad_steps_raise_before_training():
    pair = _learner_pair(2, seed=0)
    for learner in pair:
        with pytest.raises(ValueError, match="multiple"):
            learner.train(3)
        with pytest.raises(ValueError):
            learner.train(-2)
        assert learner.env_steps == 0
    _assert_same_learners(*pair)


# -- the kernels' copies of numpy's arithmetic --------------------------------------------------
def test_segment_sum_is_numpy_reduceat():
    pytest.importorskip("numba")
    from baselines.tabular.soc_pac_boy_kernels import segment_sum

    rng = np.random.default_rng(0)
    for trial in range(400):
        n = int(rng.integers(1, 40 if trial % 2 else 1500))
        values = rng.standard_normal(n) * 10.0 ** rng.integers(-9, 9, n)
        values[rng.random(n) < 0.05] = -0.0
        assert _same_bits(segment_sum(values, n), np.add.reduceat(values, [0])[0])


def test_max_over_actions_is_numpy_maximum():
    pytest.importorskip("numba")
    from baselines.tabular.soc_pac_boy_kernels import max_over_actions

    rng = np.random.default_rng(1)
    for _ in range(2000):
        q = rng.choice([0.0, -0.0, 1.0, -1.0, np.inf, -np.inf, np.nan], size=4)
        assert _same_bits(max_over_actions(q), np.maximum.reduce(q)), q


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")
@pytest.mark.parametrize("lr", [1.0, 0.1, 0.7])
def test_sequential_update_kernel_is_the_closed_form(lr):
    pytest.importorskip("numba")
    from baselines.tabular.soc_pac_boy_kernels import sequential_update as kernel_update

    rng = np.random.default_rng(int(lr * 10))
    for trial in range(300):
        size, count = int(rng.integers(1, 50)), int(rng.integers(0, 400))
        table = rng.choice([0.0, -0.0, 1.5, -3.0, 2.0**-30], size=size)
        if trial % 7 == 0:
            table[0] = np.inf
        index = rng.integers(0, size, count)
        target = rng.choice([0.0, -0.0, 0.25, 1.0, -10.0, 7.5], size=count)
        if trial % 2:
            target = np.abs(target)  # no sign bit: the lr = 1 shortcut may apply
        expected = table.copy()
        sequential_update(expected, index, target, lr)
        got = table.copy()
        head = np.full(size, -1, dtype=np.int64)
        scratch = (np.empty(count, dtype=np.int64), np.empty(count))
        powers = (1.0 - lr) ** np.arange(count + 1)
        kernel_update(got, index, target, count, lr, False, powers, head, *scratch)
        assert _same_bits(got, expected)
        assert (head == -1).all()
