"""Vector envs replay, game by game, the trajectories of single PettingZoo envs."""

from __future__ import annotations

import catalogue
import numpy as np
import pytest

from soc_envs import catch_v0
from soc_envs.vector import CatchVectorEnv, PacBoyVectorEnv


def run_single_catch(seed, message_actions, low_actions, steps, **config):
    env = catch_v0.parallel_env(**config)
    obs, _ = env.reset(seed=seed)
    trace = []
    for t in range(steps):
        obs, rewards, terms, truncs, infos = env.step({"high_0": message_actions[t], "low_0": low_actions[t]})
        trace.append((obs["high_0"].copy(), obs["low_0"].copy(), rewards["high_0"], rewards["low_0"], terms["low_0"]))
        if not env.agents:
            obs, _ = env.reset()
            trace[-1] = (*trace[-1], obs["high_0"].copy(), obs["low_0"].copy())
    return trace


@pytest.mark.parametrize("entry", catalogue.params("vector", "catch"))
def test_catch_vector_equals_single_envs(entry):
    config = entry.kwargs()
    b, steps = 4, 60
    rng = np.random.default_rng(0)
    messages = rng.integers(0, 3, size=(steps, b))
    lows = rng.integers(0, 3, size=(steps, b))
    vec = CatchVectorEnv(b, **config)
    obs, _ = vec.reset(seed=10)
    vector_trace = []
    for t in range(steps):
        obs, rewards, terminated, truncated, infos = vec.step({"high_0": messages[t], "low_0": lows[t]})
        vector_trace.append((obs, rewards, terminated, infos))
    for i in range(b):
        single = run_single_catch(10 + i, messages[:, i], lows[:, i], steps, **config)
        for t, step in enumerate(single):
            obs, rewards, terminated, infos = vector_trace[t]
            assert rewards[i, 0] == step[2] and rewards[i, 1] == step[3] and terminated[i] == step[4]
            if len(step) > 5:  # the game ended: final observation in infos, the row holds the reset
                np.testing.assert_array_equal(infos["final_observation"]["high_0"][i], step[0])
                np.testing.assert_array_equal(obs["high_0"][i], step[5])
                np.testing.assert_array_equal(obs["low_0"][i], step[6])
            else:
                np.testing.assert_array_equal(obs["high_0"][i], step[0])
                np.testing.assert_array_equal(obs["low_0"][i], step[1])


@pytest.mark.parametrize("entry", catalogue.params("vector", "pac_boy"))
def test_pac_boy_vector_equals_single_envs(entry):
    b, steps = 3, 400
    rng = np.random.default_rng(1)
    vec = PacBoyVectorEnv(b, **entry.kwargs())
    singles = [entry.parallel_env() for _ in range(b)]
    aggregator = entry.kwargs()["aggregator"]
    obs, infos = vec.reset(seed=[5, 9, 2])
    for env, seed in zip(singles, [5, 9, 2], strict=True):
        env.reset(seed=seed)
    index = {a: k for k, a in enumerate(vec.possible_agents)}
    for _ in range(steps):
        if aggregator == "sum":
            actions = rng.standard_normal((b, 77, 4)).astype(np.float32)
        else:
            actions = rng.integers(0, 4, size=(b, 77))
        obs, rewards, terminated, truncated, infos = vec.step(actions)
        for i, env in enumerate(singles):
            live = list(env.agents)
            _, r, terms, truncs, inf = env.step({a: actions[i, index[a]] for a in live})
            assert infos["flat_action"][i] == inf[live[0]]["flat_action"]
            assert infos["flat_reward"][i] == inf[live[0]]["flat_reward"]
            for a in live:
                assert rewards[i, index[a]] == r[a]
            assert terminated[i] == any(terms[a] for a in live if a.startswith("ghost"))
            assert truncated[i] == truncs[live[-1]]
            if not env.agents:
                env.reset()
            state = env.state_arrays
            expected = np.concatenate([np.full(75, state.pacboy[0]), state.pacboy[0] * 76 + state.ghosts[0]])
            np.testing.assert_array_equal(obs[i], expected)
            np.testing.assert_array_equal(infos["active"][i], [a in env.agents for a in vec.possible_agents])


def test_vector_bad_input_is_refused_before_stepping():
    vec = PacBoyVectorEnv(2)
    with pytest.raises(ValueError, match="before reset"):
        vec.step(np.zeros((2, 77), dtype=np.int64))
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.zeros((3, 77), dtype=np.int64))
    with pytest.raises(ValueError, match=r"in \[0, 4\)"):
        vec.step(np.full((2, 77), 4))
    with pytest.raises(TypeError, match="integers"):
        vec.step(np.zeros((2, 77)))
    catch = CatchVectorEnv(2)
    catch.reset(seed=0)
    with pytest.raises(ValueError, match="keys"):
        catch.step({"high_0": np.zeros(2, dtype=int)})
    with pytest.raises(ValueError, match="got 3 seeds"):
        catch.reset(seed=[1, 2, 3])
