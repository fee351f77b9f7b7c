"""The SB3 VecEnv flat views replay the Gymnasium flat views game by game."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import soc_envs  # noqa: F401

sb3_vec = pytest.importorskip("soc_envs.integrations.sb3_vec")


@pytest.mark.parametrize(
    ("make_vec", "env_id", "kwargs"),
    [
        (lambda b: sb3_vec.CatchFlatVecEnv(b, size=8), "soc_envs/Catch-v0", {"size": 8}),
        (lambda b: sb3_vec.PacBoyFlatVecEnv(b, max_cycles=40), "soc_envs/PacBoy-v0", {"max_cycles": 40}),
        (
            lambda b: sb3_vec.PacBoyFlatVecEnv(b, obs_type="features", max_cycles=40),
            "soc_envs/PacBoy-v0",
            {"obs_type": "features", "max_cycles": 40},
        ),
    ],
)
def test_vec_env_equals_flat_envs(make_vec, env_id, kwargs):
    b, steps = 3, 100
    venv = make_vec(b)
    venv.seed(20)
    obs = venv.reset()
    singles = [gym.make(env_id, **kwargs) for _ in range(b)]
    single_obs = [env.reset(seed=20 + i)[0] for i, env in enumerate(singles)]
    np.testing.assert_array_equal(obs, np.stack(single_obs))
    rng = np.random.default_rng(0)
    for _ in range(steps):
        actions = rng.integers(0, venv.action_space.n, size=b)
        obs, rewards, dones, infos = venv.step(actions)
        for i, env in enumerate(singles):
            o, r, terminated, truncated, _ = env.step(int(actions[i]))
            assert rewards[i] == r and dones[i] == (terminated or truncated)
            if dones[i]:
                np.testing.assert_array_equal(infos[i]["terminal_observation"], o)
                assert infos[i]["TimeLimit.truncated"] == truncated
                o, _ = env.reset()
            np.testing.assert_array_equal(obs[i], o)


def test_sb3_dqn_trains_on_the_vec_env():
    from stable_baselines3 import DQN

    venv = sb3_vec.CatchFlatVecEnv(4, size=24)
    venv.seed(0)
    model = DQN("MlpPolicy", venv, learning_starts=64, buffer_size=1000, seed=0, train_freq=4)
    model.learn(400)
    assert model.num_timesteps >= 400


def test_vec_env_refuses_bad_actions():
    venv = sb3_vec.CatchFlatVecEnv(2, size=8)
    with pytest.raises(ValueError, match="before reset"):
        venv.step_async(np.zeros(2, dtype=int))
    venv.reset()
    with pytest.raises(ValueError, match="int\\[2\\]"):
        venv.step_async(np.zeros(3, dtype=int))
    with pytest.raises(ValueError, match=r"\[0, 3\)"):
        venv.step_async(np.array([0, 3]))
