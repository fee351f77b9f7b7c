"""The flat single-agent views: Gymnasium's and SB3's checkers, and what their infos carry."""

from __future__ import annotations

import catalogue
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import soc_envs  # noqa: F401 - registers the envs
from soc_envs import pac_boy_v0
from soc_envs.core import pac_boy_soc

FLAT_CASES = catalogue.flat_params("check")


@pytest.mark.parametrize("config", FLAT_CASES)
def test_gymnasium_check_env(config):
    for mode in (None, "rgb_array", "ansi"):
        env = gym.make(config.gym_id, **config.kwargs(render_mode=mode))
        gym_check_env(env.unwrapped, skip_render_check=mode is None)
        env.close()


@pytest.mark.parametrize("config", FLAT_CASES)
def test_sb3_check_env(config):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3_checker.check_env(gym.make(config.gym_id, **config.kwargs()).unwrapped, warn=True)


def test_catch_flat_spaces_and_episode():
    env = gym.make("soc_envs/Catch-v0", size=48)
    obs, _ = env.reset(seed=3)
    assert obs.shape == (1, 48, 48) and obs.dtype == np.uint8
    assert env.action_space.n == 3
    steps, done = 0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(1)
        steps += 1
        done = terminated or truncated
        np.testing.assert_array_equal(info["agent_rewards"], [reward, reward])
    assert steps == 47 and terminated and reward in (-1.0, 1.0)


def test_pac_boy_flat_matches_the_parallel_env():
    """Same seed and flat actions: the flat view and the SoC env see the same game."""
    flat = gym.make("soc_envs/PacBoy-v0", obs_type="features").unwrapped
    par = pac_boy_v0.parallel_env(aggregator="projection")
    obs, info = flat.reset(seed=11)
    par.reset(seed=11)
    rng = np.random.default_rng(0)
    for _ in range(300):
        assert np.array_equal(np.nonzero(obs)[0], info["active_features"])
        assert np.array_equal(par.state(), soc_image(par))
        live = list(par.agents)
        action = int(rng.integers(4))
        obs, reward, terminated, truncated, info = flat.step(action)
        # the projection aggregator passes agent 0's action through; every agent votes the same
        _, rewards, _, _, infos = par.step(dict.fromkeys(live, action))
        assert infos[live[0]]["flat_reward"] == reward
        split = info["agent_rewards"]
        assert split.shape == (77,) and split.sum() == pytest.approx(reward)
        for agent, r in rewards.items():
            assert split[par.possible_agents.index(agent)] == r
        if terminated or truncated:
            assert not par.agents
            break


def soc_image(par):
    from soc_envs.core import pac_boy

    return pac_boy.image(par.state_arrays)[0]


def test_pac_boy_features_have_about_forty_ones():
    env = gym.make("soc_envs/PacBoy-v0", obs_type="features")
    counts = []
    for seed in range(200):
        obs, info = env.reset(seed=seed)
        assert obs.shape == (pac_boy_soc.NUM_FEATURES,) == (17252,)
        counts.append(int(obs.sum()))
        assert obs.sum() == info["active_agents"].sum()
    assert 38.5 < np.mean(counts) < 40.5  # 37.5 fruit agents + 2 ghost agents on average


def test_sb3_dqn_runs_on_the_flat_view():
    sb3 = pytest.importorskip("stable_baselines3")
    model = sb3.DQN("MlpPolicy", gym.make("soc_envs/PacBoy-v0"), learning_starts=50, buffer_size=500, seed=0)
    model.learn(total_timesteps=120)
    action, _ = model.predict(model.get_env().reset(), deterministic=True)
    assert action.shape == (1,)
