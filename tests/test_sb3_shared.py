"""SharedPolicyVecEnv: one SB3 policy over every agent's slot, with dead slots and episode ends."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO  # noqa: E402

from soc_envs import catch_v0, pac_boy_v0  # noqa: E402
from soc_envs.core import pac_boy_maze as maze  # noqa: E402
from soc_envs.integrations.sb3_shared import SharedPolicyVecEnv, pac_boy_shared_observation  # noqa: E402


def test_pac_boy_slots_dead_agents_and_episode_end():
    par = pac_boy_v0.parallel_env(max_cycles=50)
    venv = SharedPolicyVecEnv(par)
    assert venv.num_envs == 77 and venv.observation_space.shape == (153,)
    venv.seed(4)
    obs = venv.reset()
    live = np.array([a in par.agents for a in par.possible_agents])
    assert obs.shape == (77, 153) and obs.dtype == np.float32
    assert (obs[~live] == 0).all()  # dead slots are zero
    assert (obs[live, :-1].sum(axis=1) == 2).all() and obs[live, -1].sum() == 2  # 2 one-hots; the 2 ghosts flagged
    rng = np.random.default_rng(0)
    eaten_seen = False
    for t in range(50):
        before = set(par.agents)
        obs, rewards, dones, infos = venv.step(rng.integers(4, size=77))
        assert rewards.dtype == np.float32 and dones.shape == (77,)
        for i, agent in enumerate(par.possible_agents):
            assert infos[i]["agent"] == agent
            if agent not in before:
                assert rewards[i] == 0 and not infos[i]["live"]
        if t < 49:
            eaten = [i for i, d in enumerate(dones) if d]
            for i in eaten:  # a fruit agent finished: done in its slot only, its last observation kept
                assert rewards[i] == 1.0 and infos[i]["terminal_observation"].shape == (153,)
                assert not infos[i]["TimeLimit.truncated"]
                assert (obs[i] == 0).all()
                eaten_seen = True
            assert not dones[[par.possible_agents.index(g) for g in ("ghost_0", "ghost_1")]].any()
    # step 50 truncated the episode: every slot done, the env already reset
    assert dones.all() and infos[-1]["TimeLimit.truncated"]
    assert len(par.agents) > 2 and (obs.sum(axis=1) > 0).sum() == len(par.agents)
    assert eaten_seen


def test_shared_observation_identifies_the_agent():
    fruit = pac_boy_shared_observation("fruit_3", np.array(10))
    assert fruit[10] == 1 and fruit[maze.NUM_CELLS + maze.FRUIT_CELLS[3]] == 1 and fruit[-1] == 0
    ghost = pac_boy_shared_observation("ghost_1", np.array([10, 20]))
    assert ghost[10] == 1 and ghost[maze.NUM_CELLS + 20] == 1 and ghost[-1] == 1
    with pytest.raises(ValueError, match="Pac-Boy"):
        pac_boy_shared_observation("high_0", np.array(1))


def test_same_seed_same_rollout():
    def run():
        venv = SharedPolicyVecEnv(pac_boy_v0.parallel_env(max_cycles=20))
        venv.seed(1)
        out = [venv.reset()]
        rng = np.random.default_rng(2)
        for _ in range(25):
            obs, rewards, dones, _ = venv.step(rng.integers(4, size=77))
            out += [obs, rewards, dones]
        return out

    assert all(np.array_equal(a, b) for a, b in zip(run(), run(), strict=True))


def test_ppo_trains_on_the_shared_view():
    venv = SharedPolicyVecEnv(pac_boy_v0.parallel_env(max_cycles=30))
    venv.seed(0)
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=77 * 4, n_epochs=1, seed=0, device="cpu")
    model.learn(77 * 32)
    votes, _ = model.predict(np.stack([pac_boy_shared_observation("fruit_0", np.array(5))]), deterministic=True)
    assert votes.shape == (1,) and 0 <= votes[0] < 4


def test_bad_input():
    with pytest.raises(TypeError, match="ParallelEnv"):
        SharedPolicyVecEnv(catch_v0.env())
    with pytest.raises(ValueError, match="observation"):
        SharedPolicyVecEnv(catch_v0.parallel_env())  # the screen and the box differ
    with pytest.raises(ValueError, match="action space"):
        SharedPolicyVecEnv(catch_v0.parallel_env(aggregator="sum"))  # Discrete(3) messages vs Box(3) Q-values
    venv = SharedPolicyVecEnv(pac_boy_v0.parallel_env())
    with pytest.raises(ValueError, match="reset"):
        venv.step_async(np.zeros(77, dtype=np.int64))
    venv.reset()
    with pytest.raises(ValueError, match="shape"):
        venv.step_async(np.zeros(3, dtype=np.int64))


def test_docs_recipe_runs():
    import re
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "integrations" / "sb3.md").read_text()
    for block in re.findall(r"```python\n(.*?)```", doc, flags=re.S):
        exec(compile(block, "docs/integrations/sb3.md", "exec"), {})
