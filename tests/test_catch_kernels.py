"""The numba backend of CatchVectorEnv equals the numpy backend bit for bit.

``tests/test_catch_fast_paths.py`` checks both backends against a frozen copy of the
original code; this file runs the two backends side by side on long runs (the random
blocks refilled, every episode end kind), on every input path (the usual int64 arrays,
other dtypes, preference aggregators), on bad input, and checks the backend choice.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from bitwise import assert_same

from soc_envs import kernels
from soc_envs.aggregators import PREFERENCES, Projection
from soc_envs.vector import CatchVectorEnv

pytest.importorskip("numba")


def snapshot(result):
    """A deep copy of a step's result (copy=False buffers change at the next call)."""
    if isinstance(result, dict):
        return {k: snapshot(v) for k, v in result.items()}
    if isinstance(result, tuple):
        return tuple(snapshot(v) for v in result)
    return np.array(result, copy=True)


def twins(b, **kwargs):
    return CatchVectorEnv(b, backend="numba", **kwargs), CatchVectorEnv(b, backend="numpy", **kwargs)


def random_actions(rng, env, b, dtype=np.int64):
    messages = rng.integers(0, env.config.num_messages, b).astype(dtype)
    if env.aggregator.input_kind == PREFERENCES:
        return {"high_0": messages, "low_0": rng.standard_normal((b, 3)).astype(np.float32).round(1)}
    return {"high_0": messages, "low_0": rng.integers(0, 3, b).astype(dtype)}


CONFIGS = [
    {"size": 5},  # 4-step episodes: 1100 steps cross the 256-uniform block refill of every game
    {"size": 24, "comm_penalty": 0.05, "asi": 3},
    {"size": 9, "bbox": 4, "max_cycles": 3, "asi": 2, "comm_reward": 0.0},
    {"size": 6, "bbox": 6, "asi": 7, "high_gamma": 0.5},
    {"size": 12, "bbox": 1, "asi": 1},
    {"size": 8, "aggregator": Projection(epsilon=0.3)},
    {"size": 8, "aggregator": "sum"},
]


@pytest.mark.parametrize("copy", [True, False])
@pytest.mark.parametrize("kwargs", CONFIGS, ids=lambda c: ",".join(f"{k}={v}" for k, v in c.items()))
def test_numba_equals_numpy_over_many_episodes(kwargs, copy):
    b, steps = 5, 1100 if kwargs["size"] == 5 else 150
    ours, ref = twins(b, copy=copy, **kwargs)
    assert (ours.backend, ref.backend) == ("numba", "numpy")
    seeds = [3, 1, 4, 1, 5]
    assert_same(snapshot(ours.reset(seed=seeds)), snapshot(ref.reset(seed=seeds)))
    rng = np.random.default_rng(0)
    ends = 0
    for t in range(steps):
        actions = random_actions(rng, ref, b)
        got, expected = snapshot(ours.step(actions)), snapshot(ref.step(actions))
        assert_same(got, expected, f"step {t}")
        ends += "final_observation" in expected[4]
    assert ends >= steps // kwargs["size"]
    np.testing.assert_array_equal(ours._uniforms._position, ref._uniforms._position)
    if kwargs["size"] == 5:
        assert ends > 256  # every game's block of uniforms was refilled at least once
    assert_same(snapshot(ours.reset()), snapshot(ref.reset()))  # unseeded: the streams go on


@pytest.mark.parametrize("b", [1, 2, 64])
def test_numba_equals_numpy_at_several_batch_sizes(b):
    for copy in (True, False):
        ours, ref = twins(b, copy=copy, size=7, max_cycles=5)
        assert_same(snapshot(ours.reset(seed=11)), snapshot(ref.reset(seed=11)))
        rng = np.random.default_rng(b)
        for t in range(40):
            actions = random_actions(rng, ref, b)
            assert_same(snapshot(ours.step(actions)), snapshot(ref.step(actions)), f"copy={copy} step {t}")


@pytest.mark.parametrize("dtype", [np.int32, np.uint8, "list", "0-d"])
def test_other_action_types_take_the_checked_path_and_agree(dtype):
    b = 3
    ours, ref = twins(b, size=6)
    ours.reset(seed=2), ref.reset(seed=2)
    rng = np.random.default_rng(1)
    for t in range(12):
        actions = random_actions(rng, ref, b)
        if dtype == "list":
            actions = {k: v.tolist() for k, v in actions.items()}
        elif dtype != "0-d":
            actions = {k: v.astype(dtype) for k, v in actions.items()}
        assert_same(snapshot(ours.step(actions)), snapshot(ref.step(actions)), f"step {t}")
    strided = {"high_0": np.arange(2 * b, dtype=np.int64)[::2] % 3, "low_0": np.arange(b, dtype=np.int64)[::-1] % 3}
    assert_same(snapshot(ours.step(strided)), snapshot(ref.step(strided)))


BAD_ACTIONS = [
    ({"high_0": np.array([0, 3, 1]), "low_0": np.array([0, 1, 2])}, ValueError),
    ({"high_0": np.array([0, 1, 1]), "low_0": np.array([0, -1, 2])}, ValueError),
    ({"high_0": np.array([0, 1, 1]), "low_0": np.array([0, 1, 2**40])}, ValueError),
    ({"high_0": np.array([0, 1]), "low_0": np.array([0, 1, 2])}, ValueError),
    ({"high_0": np.array([0.0, 1.0, 1.0]), "low_0": np.array([0, 1, 2])}, TypeError),
    ({"high_0": np.array([0, 1, 1])}, ValueError),
]


@pytest.mark.parametrize("copy", [True, False])
@pytest.mark.parametrize("bad, error", BAD_ACTIONS)
def test_bad_actions_raise_the_same_errors_and_change_nothing(bad, error, copy):
    b = 3
    ours, ref = twins(b, copy=copy, size=5)
    ours.reset(seed=9), ref.reset(seed=9)
    good = {"high_0": np.array([2, 0, 1]), "low_0": np.array([1, 2, 0])}
    for _ in range(2):
        ours.step(good), ref.step(good)
    ints, ret = ours._ints.copy(), ours._state.interval_return.copy()
    before = snapshot(ours._screens(False)) if not copy else None
    with pytest.raises(error) as raised:
        ours.step(bad)
    with pytest.raises(error) as expected:
        ref.step(bad)
    assert str(raised.value) == str(expected.value)
    np.testing.assert_array_equal(ours._ints, ints)
    np.testing.assert_array_equal(ours._state.interval_return, ret)
    if not copy:
        assert_same(snapshot(ours._screens(False)), before)
    for _ in range(6):  # and the games go on exactly as the numpy env's, episode ends included
        assert_same(snapshot(ours.step(good)), snapshot(ref.step(good)))


def test_copy_false_buffers_are_read_only_views_of_one_buffer_each():
    env = CatchVectorEnv(4, copy=False, backend="numba", size=5)
    first, _ = env.reset(seed=0)
    actions = {"high_0": np.zeros(4, dtype=np.int64), "low_0": np.ones(4, dtype=np.int64)}
    finals = []
    for _ in range(9):  # two episode ends
        obs, *_, infos = env.step(actions)
        for agent in obs:
            assert np.shares_memory(obs[agent], first[agent]) and not obs[agent].flags.writeable
        if "final_observation" in infos:
            finals.append(infos["final_observation"])
    assert len(finals) == 2
    for agent in finals[0]:
        assert np.shares_memory(finals[0][agent], finals[1][agent]) and not finals[1][agent].flags.writeable
        assert not np.shares_memory(finals[0][agent], first[agent])


def test_copy_true_observations_stay_as_returned():
    env = CatchVectorEnv(3, backend="numba", size=5)
    kept = [env.reset(seed=1)[0]]
    values = [snapshot(kept[0])]
    actions = {"high_0": np.array([0, 1, 2]), "low_0": np.array([2, 1, 0])}
    for _ in range(10):
        obs, *_, infos = env.step(actions)
        kept.append(obs)
        values.append(snapshot(obs))
        if "final_observation" in infos:
            kept.append(infos["final_observation"])
            values.append(snapshot(infos["final_observation"]))
    for obs, value in zip(kept, values, strict=True):
        assert_same(obs, value)


def test_backend_choice(monkeypatch):
    monkeypatch.delenv(kernels.ENV_VAR, raising=False)
    assert CatchVectorEnv(2).backend == "numba"  # auto, numba installed
    assert CatchVectorEnv(2, backend="numpy").backend == "numpy"
    monkeypatch.setenv(kernels.ENV_VAR, "numpy")
    assert CatchVectorEnv(2).backend == "numpy"
    assert CatchVectorEnv(2, backend="numba").backend == "numba"  # an explicit choice wins
    monkeypatch.setenv(kernels.ENV_VAR, "fortran")
    with pytest.raises(ValueError, match="SOC_ENVS_BACKEND must be 'numpy' or 'numba', got 'fortran'"):
        CatchVectorEnv(2)
    monkeypatch.delenv(kernels.ENV_VAR)
    with pytest.raises(ValueError, match="unknown backend 'cuda'"):
        CatchVectorEnv(2, backend="cuda")
    with pytest.raises(TypeError, match="backend must be a string"):
        CatchVectorEnv(2, backend=None)
    monkeypatch.setattr(kernels, "numba_available", lambda: False)
    assert kernels.resolve_backend("auto") == "numpy"
    with pytest.raises(ValueError, match=r'pip install "soc-envs\[fast\]"'):
        CatchVectorEnv(2, backend="numba")


def test_import_soc_envs_and_the_numpy_backend_do_not_import_numba():
    code = (
        "import sys, numpy as np\n"
        "import soc_envs, soc_envs.vector\n"
        "from soc_envs import catch_v0, pac_boy_v0\n"
        "env = soc_envs.vector.CatchVectorEnv(2, backend='numpy'); env.reset(seed=0)\n"
        "env.step({'high_0': np.zeros(2, dtype=np.int64), 'low_0': np.zeros(2, dtype=np.int64)})\n"
        "catch_v0.parallel_env().reset(seed=0)\n"
        "assert 'numba' not in sys.modules, 'numba was imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_the_kernel_cache_is_named_after_every_kernel_source(monkeypatch, tmp_path):
    sources = kernels.kernel_sources()
    assert {"__init__.py", "catch.py", "pac_boy.py", "streams.py"} <= {path.name for path in sources}
    assert all("soc_envs" in path.parts for path in sources)  # soc_envs never reads baselines' files
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    folder = kernels.cache_dir.__wrapped__()
    assert folder.startswith(str(tmp_path)) and folder == kernels.cache_dir.__wrapped__()
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    other = kernels.cache_dir.__wrapped__()
    assert other.startswith(str(tmp_path / "xdg" / "soc-envs" / "numba"))
    assert other.rsplit("/", 1)[1] == folder.rsplit("/", 1)[1]  # the same sources, the same hash
    from baselines.tabular import soc_pac_boy_kernels

    learner_key = kernels.cache_dir.__wrapped__((soc_pac_boy_kernels.__file__,))
    assert learner_key != other  # a learner's kernels get a key of their own
