"""Our adapter inside RLlib itself: RLlib's own episode bookkeeping and one PPO iteration.

Needs ``ray[rllib]`` (which pins gymnasium 1.2.2, so it lives in an environment of its
own: ``.ci/rllib``); skipped in the main test environment, where
``tests/test_multi_agent_contract.py`` checks the same contract without RLlib.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("ray.rllib.env.multi_agent_episode", exc_type=ImportError)

from ray.rllib.env.multi_agent_env import MultiAgentEnv  # noqa: E402
from ray.rllib.env.multi_agent_episode import MultiAgentEpisode  # noqa: E402

from soc_envs import catch_v0, pac_boy_v0  # noqa: E402
from soc_envs.integrations.rllib import SoCMultiAgentEnv, env_creator, policy_mapping_fn  # noqa: E402


@pytest.mark.parametrize(
    "make",
    [
        lambda: catch_v0.parallel_env(size=10, asi=3),
        lambda: catch_v0.parallel_env(size=10, max_cycles=5),
        lambda: pac_boy_v0.parallel_env(obs_type="one_hot", max_cycles=100),
    ],
)
def test_rllib_episode_accepts_our_steps(make):
    """RLlib's MultiAgentEpisode raises MultiAgentEnvError on any breach of its env contract."""
    env = SoCMultiAgentEnv(make())
    assert isinstance(env, MultiAgentEnv)
    rng = np.random.default_rng(0)
    for seed in range(2):
        episode = MultiAgentEpisode(
            observation_space=env.observation_spaces,
            action_space=env.action_spaces,
            agent_to_module_mapping_fn=policy_mapping_fn,
        )
        obs, infos = env.reset(seed=seed)
        episode.add_env_reset(observations=obs, infos=infos)
        while not episode.is_done:
            actions = {a: int(rng.integers(env.action_spaces[a].n)) for a in episode.get_agents_to_act()}
            obs, rewards, terms, truncs, infos = env.step(actions)
            episode.add_env_step(obs, actions, rewards, infos, terminateds=terms, truncateds=truncs)
        assert env.agents == []
        # RLlib marks an episode terminated once all its agents are done, truncated ones included;
        # its truncation flag is our truncateds["__all__"]
        assert episode.is_truncated == truncs["__all__"] != terms["__all__"]


def test_ppo_one_iteration_one_module_per_group():
    import ray
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.tune.registry import register_env

    from soc_envs.integrations.rllib import flatten_observations

    register_env("soc_catch_test", env_creator("catch_v0"))
    config = (
        PPOConfig()
        .environment("soc_catch_test", env_config={"size": 8})
        .multi_agent(policies={"high", "low"}, policy_mapping_fn=policy_mapping_fn)
        .env_runners(num_env_runners=0, env_to_module_connector=flatten_observations)
        .training(train_batch_size_per_learner=64, minibatch_size=32, num_epochs=1)
        .debugging(seed=0)
    )
    ray.init(num_cpus=1, include_dashboard=False, ignore_reinit_error=True)
    try:
        algo = config.build_algo()
        result = algo.train()
        algo.stop()
    finally:
        ray.shutdown()
    assert result["env_runners"]["num_env_steps_sampled_lifetime"] >= 64
    assert set(result["env_runners"]["module_episode_returns_mean"]) == {"high", "low"}
