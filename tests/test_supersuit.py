"""SuperSuit 3.11 over the one-space view: Catch works; Pac-Boy's varying agent set does not (recorded)."""

from __future__ import annotations

import numpy as np
import pytest

supersuit = pytest.importorskip("supersuit")

from soc_envs import catch_v0, pac_boy_v0  # noqa: E402
from soc_envs.integrations.one_space import OneSpace  # noqa: E402


def catch_view():
    return OneSpace(catch_v0.parallel_env(size=10))


def test_catch_vector_env_steps_copies_like_the_view():
    """pettingzoo_env_to_vec_env_v1 + concat_vec_envs_v1: slot k*2 + i is agent i of copy k, auto-reset included."""
    copies, seed = 3, 5
    venv = supersuit.concat_vec_envs_v1(
        supersuit.pettingzoo_env_to_vec_env_v1(catch_view()), copies, num_cpus=0, base_class="gymnasium"
    )
    assert venv.num_envs == 2 * copies and venv.observation_space.shape == (2 + 103,)
    views = [catch_view() for _ in range(copies)]
    obs, _ = venv.reset(seed=seed)
    expected = [v.reset(seed=seed + k)[0] for k, v in enumerate(views)]
    np.testing.assert_array_equal(obs, np.stack([row for rows in expected for row in rows.values()]))
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(30):  # Catch 10 lasts 9 steps: 3 episode ends per copy
        actions = rng.integers(3, size=2 * copies)
        obs, rewards, terms, truncs, infos = venv.step(actions)
        rows = []
        for k, view in enumerate(views):
            step_rows, step_rewards, step_terms, _, _ = view.step(
                {"high_0": int(actions[2 * k]), "low_0": int(actions[2 * k + 1])}
            )
            assert rewards[2 * k : 2 * k + 2].tolist() == [np.float32(r) for r in step_rewards.values()]
            assert terms[2 * k : 2 * k + 2].tolist() == list(step_terms.values())
            if not view.agents:  # SuperSuit resets at once; the last rows go to the infos
                ends += 1
                np.testing.assert_array_equal(infos[2 * k + 1]["terminal_observation"], step_rows["low_0"])
                step_rows, _ = view.reset()
            rows += list(step_rows.values())
        np.testing.assert_array_equal(obs, np.stack(rows))
        assert not truncs.any()
    assert ends == 3 * copies
    venv.close()


def test_catch_without_the_view_fails():
    with pytest.raises(AssertionError, match="observation spaces not consistent"):
        supersuit.pettingzoo_env_to_vec_env_v1(catch_v0.parallel_env())


@pytest.mark.skipif(supersuit.__version__ != "3.11.0", reason="records SuperSuit 3.11.0's behaviour")
def test_pac_boy_limits_of_supersuit_3_11():
    # about half of the fruit agents are absent at reset: MarkovVectorEnv needs every agent, black death too
    for env in (OneSpace(pac_boy_v0.parallel_env()), supersuit.black_death_v3(OneSpace(pac_boy_v0.parallel_env()))):
        with pytest.raises(AssertionError, match="agent death"):
            supersuit.pettingzoo_env_to_vec_env_v1(env).reset(seed=0)
    # every fruit present at reset: the first fruit eaten leaves the agent set
    venv = supersuit.pettingzoo_env_to_vec_env_v1(OneSpace(pac_boy_v0.parallel_env(fruit_probability=1.0)))
    venv.reset(seed=0)
    with pytest.raises(AssertionError, match="varying numbers of active agents"):
        for t in range(300):
            venv.step(np.random.default_rng(t).integers(4, size=77))
    # with black death, 3.11 ends an episode only when its agents are terminated *and* truncated:
    # a truncation alone goes unseen, and the next step reaches our env after its end
    view = OneSpace(pac_boy_v0.parallel_env(fruit_probability=1.0, max_cycles=5))
    venv = supersuit.pettingzoo_env_to_vec_env_v1(supersuit.black_death_v3(view))
    venv.reset(seed=0)
    for _ in range(5):
        _, _, terms, truncs, _ = venv.step(np.zeros(77, dtype=np.int64))
        assert not terms.any() and not truncs.any()  # step 5 truncated the episode, unreported
    assert not view.agents
    with pytest.raises(ValueError, match="after the episode ended"):
        venv.step(np.zeros(77, dtype=np.int64))


@pytest.mark.skipif(supersuit.__version__ != "3.11.0", reason="records SuperSuit 3.11.0's behaviour")
def test_sb3_ppo_runs_on_the_catch_view_without_a_seed():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    def venv():
        vec = supersuit.pettingzoo_env_to_vec_env_v1(OneSpace(catch_v0.parallel_env(size=10), dtype="float32"))
        return supersuit.concat_vec_envs_v1(vec, 2, num_cpus=0, base_class="stable_baselines3")

    model = PPO("MlpPolicy", venv(), n_steps=16, batch_size=64, n_epochs=1, device="cpu")
    model.learn(128)
    assert model.num_timesteps == 128
    # SB3 seeds its env with env.seed(), which SuperSuit's SB3 wrapper lacks
    with pytest.raises(AttributeError, match="'ConcatVecEnv' object has no attribute 'seed'"):
        PPO("MlpPolicy", venv(), n_steps=16, batch_size=64, n_epochs=1, seed=0, device="cpu").learn(64)
