"""The vector envs' surface for adapters: ``step_flat``, ``reset_games`` and ``state``."""

from __future__ import annotations

import dataclasses
from copy import deepcopy

import numpy as np
import pytest

from soc_envs import catch_v0, pac_boy_v0
from soc_envs.kernels import numba_available
from soc_envs.vector import CatchVectorEnv, PacBoyVectorEnv

BACKENDS = ["numpy", "numba"] if numba_available() else ["numpy"]


def assert_same(ours, expected, what=""):
    """Equal values of equal dtypes, through tuples, dicts and dataclasses."""
    if dataclasses.is_dataclass(ours):
        for field in dataclasses.fields(ours):
            assert_same(getattr(ours, field.name), getattr(expected, field.name), f"{what}.{field.name}")
    elif isinstance(ours, dict):
        assert ours.keys() == expected.keys(), what
        for key in ours:
            assert_same(ours[key], expected[key], f"{what}[{key!r}]")
    elif isinstance(ours, tuple):
        for k, (a, b) in enumerate(zip(ours, expected, strict=True)):
            assert_same(a, b, f"{what}[{k}]")
    else:
        assert np.asarray(ours).dtype == np.asarray(expected).dtype, what
        np.testing.assert_array_equal(ours, expected, err_msg=what)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("copy", [True, False])
def test_catch_step_flat_is_step_with_those_flat_actions(backend, copy):
    b = 4
    ours = CatchVectorEnv(b, size=6, max_cycles=7, copy=copy, backend=backend)
    reference = CatchVectorEnv(b, size=6, max_cycles=7, copy=copy, backend=backend)
    assert ours.state is None
    assert_same(ours.reset(seed=3), reference.reset(seed=3), "reset")
    rng = np.random.default_rng(0)
    for t in range(40):
        flat, messages = rng.integers(0, 3, b), rng.integers(0, 3, b)
        if t % 2:
            out = ours.step_flat(flat, messages)
        else:  # no messages: message 0 in every game
            out, messages = ours.step_flat(flat), np.zeros(b, dtype=np.int64)
        assert_same(out, reference.step({"high_0": messages, "low_0": flat}), f"step {t}")
        assert out[4]["flat_action"] is not flat
        assert_same(ours.state, reference.state, f"state {t}")


@pytest.mark.parametrize("backend", BACKENDS)
def test_pac_boy_step_flat_is_step_with_those_flat_actions(backend):
    b = 4
    ours = PacBoyVectorEnv(b, max_cycles=25, fruit_probability=0.05, backend=backend)
    reference = PacBoyVectorEnv(b, max_cycles=25, fruit_probability=0.05, backend=backend)
    assert_same(ours.reset(seed=[1, 2, 3, 4]), reference.reset(seed=[1, 2, 3, 4]), "reset")
    rng = np.random.default_rng(1)
    ends = 0
    for t in range(60):
        expected = reference.step(rng.integers(0, 4, (b, 77)))  # the aggregator's flat actions ...
        flat = expected[4]["flat_action"].copy()
        out = ours.step_flat(flat)  # ... given straight to the game
        assert_same(out, expected, f"step {t}")
        assert_same(ours.state, reference.state, f"state {t}")
        ends += int((out[2] | out[3]).sum())
    assert ends > 0


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("copy", [True, False])
def test_catch_reset_games_restarts_them_as_a_single_env_reset_would(backend, copy):
    b, seed = 3, 10
    vec = CatchVectorEnv(b, size=7, copy=copy, backend=backend)
    singles = [catch_v0.parallel_env(size=7) for _ in range(b)]
    vec.reset(seed=seed)
    for i, env in enumerate(singles):
        env.reset(seed=seed + i)
    rng = np.random.default_rng(2)
    for t in range(30):
        messages, lows = rng.integers(0, 3, b), rng.integers(0, 3, b)
        obs, rewards, *_ = vec.step({"high_0": messages, "low_0": lows})
        for i, env in enumerate(singles):
            o, r, *_ = env.step({"high_0": int(messages[i]), "low_0": int(lows[i])})
            if not env.agents:
                o, _ = env.reset()
            assert (rewards[i, 0], rewards[i, 1]) == (r["high_0"], r["low_0"])
            for agent in o:
                np.testing.assert_array_equal(obs[agent][i], o[agent])
        if t in (3, 11):  # mid-episode: restart games 0 and 2 (then 1)
            rows = [0, 2] if t == 3 else np.array([1])
            obs, infos = vec.reset_games(rows)
            for i in np.atleast_1d(rows):
                o, _ = singles[i].reset()
                for agent in o:
                    np.testing.assert_array_equal(obs[agent][i], o[agent])
            assert infos["decision_step"].dtype == bool and infos["decision_step"][rows].all()


@pytest.mark.parametrize("backend", BACKENDS)
def test_pac_boy_reset_games_restarts_them_as_a_single_env_reset_would(backend):
    b, seeds = 3, [5, 9, 2]
    vec = PacBoyVectorEnv(b, backend=backend, max_cycles=40)
    singles = [pac_boy_v0.parallel_env(max_cycles=40) for _ in range(b)]
    vec.reset(seed=seeds)
    for env, seed in zip(singles, seeds, strict=True):
        env.reset(seed=seed)
    index = {a: k for k, a in enumerate(vec.possible_agents)}
    rng = np.random.default_rng(3)

    def check(obs, infos):
        for i, env in enumerate(singles):
            state = env.state_arrays
            expected = np.concatenate([np.full(75, state.pacboy[0]), state.pacboy[0] * 76 + state.ghosts[0]])
            np.testing.assert_array_equal(obs[i], expected)
            np.testing.assert_array_equal(infos["active"][i], [a in env.agents for a in vec.possible_agents])
            for name in ("pacboy", "ghosts", "fruits", "t"):
                np.testing.assert_array_equal(getattr(vec.state, name)[i], getattr(state, name)[0])

    for t in range(60):
        votes = rng.integers(0, 4, (b, 77))
        obs, _, _, _, infos = vec.step(votes)
        for i, env in enumerate(singles):
            env.step({a: votes[i, index[a]] for a in env.agents})
            if not env.agents:
                env.reset()
        check(obs, infos)
        if t in (4, 17):
            rows = [2, 0] if t == 4 else [1]
            for i in rows:
                singles[i].reset()
            check(*vec.reset_games(rows))


def test_bad_input_to_step_flat_and_reset_games_is_refused_before_any_game_moves():
    for vec, flat_high in ((CatchVectorEnv(2, size=6), 3), (PacBoyVectorEnv(2), 4)):
        with pytest.raises(ValueError, match="before reset"):
            vec.step_flat(np.zeros(2, dtype=np.int64))
        with pytest.raises(ValueError, match="before reset"):
            vec.reset_games([0])
        vec.reset(seed=0)
        before = deepcopy(vec.state)
        bad_actions = [
            (ValueError, "shape", np.zeros(3, dtype=np.int64)),
            (TypeError, "integers", np.zeros(2)),
            (ValueError, rf"in \[0, {flat_high}\)", np.array([0, flat_high])),
            (ValueError, rf"in \[0, {flat_high}\)", np.array([-1, 0])),
        ]
        for error, match, actions in bad_actions:
            with pytest.raises(error, match=match):
                vec.step_flat(actions)
        bad_rows = [
            (ValueError, "1-D", [[0]]),
            (TypeError, "mask", np.array([True, False])),
            (ValueError, r"in \[0, 2\)", [2]),
            (ValueError, r"in \[0, 2\)", [-1]),
            (ValueError, "distinct", [1, 1]),
        ]
        for error, match, rows in bad_rows:
            with pytest.raises(error, match=match):
                vec.reset_games(rows)
        vec.reset_games([])  # nothing restarts
        assert_same(vec.state, before, type(vec).__name__)
    catch = CatchVectorEnv(2, size=6)
    catch.reset(seed=0)
    with pytest.raises(ValueError, match="high_0"):
        catch.step_flat(np.zeros(2, dtype=np.int64), messages=np.array([0, 9]))
