"""RLlib's own ``ParallelPettingZooEnv`` on our envs: what works (Catch) and what fails (Pac-Boy), as documented.

Needs ``ray[rllib]``; skipped without it (``.ci/rllib`` runs it in an environment of its
own). See docs/integrations/rllib.md, "RLlib's own ParallelPettingZooEnv".
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("ray.rllib.env.wrappers.pettingzoo_env", exc_type=ImportError)

from ray.rllib.env.multi_agent_episode import MultiAgentEpisode  # noqa: E402
from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv  # noqa: E402
from ray.rllib.utils.pre_checks.env import check_multiagent_environments  # noqa: E402

from soc_envs import catch_v0, pac_boy_v0  # noqa: E402


def group_of(agent_id, *args, **kwargs):
    return agent_id.split("_")[0]  # high_0 -> "high", fruit_12 -> "fruit"


def play(env, episode_count, rng):
    """Random episodes through RLlib's MultiAgentEpisode (which checks RLlib's env contract)."""
    episodes = []
    for seed in range(episode_count):
        episode = MultiAgentEpisode(observation_space=env.observation_space, action_space=env.action_space)
        obs, infos = env.reset(seed=seed)
        episode.add_env_reset(observations=obs, infos=infos)
        while not episode.is_done:
            actions = {a: int(rng.integers(env.par_env.action_space(a).n)) for a in episode.get_agents_to_act()}
            obs, rewards, terms, truncs, infos = env.step(actions)
            episode.add_env_step(obs, actions, rewards, infos, terminateds=terms, truncateds=truncs)
        episodes.append((episode, terms, truncs))
    return episodes


@pytest.mark.parametrize("max_cycles", [None, 5])
def test_catch_episodes_through_the_stock_wrapper(max_cycles):
    env = ParallelPettingZooEnv(catch_v0.parallel_env(size=10, max_cycles=max_cycles))
    assert sorted(env.possible_agents) == ["high_0", "low_0"]
    assert set(env.observation_space.spaces) == {"high_0", "low_0"}  # the fixed agent set: every space
    check_multiagent_environments(env)  # RLlib's own env check passes
    for episode, terms, truncs in play(env, 3, np.random.default_rng(0)):
        assert len(episode) == (9 if max_cycles is None else 5)
        assert episode.is_terminated == terms["__all__"] == (max_cycles is None)
        assert episode.is_truncated == truncs["__all__"] == (max_cycles is not None)


def test_catch_samples_and_updates_ppo_with_rllibs_flatten_observations():
    """RLlib's EnvRunner and a PPO learner update, one module per group, on the stock wrapper.

    ``FlattenObservations`` is needed: without it the uint8 screens reach the default
    encoder's Linear layer as Byte tensors (RuntimeError, checked by hand).
    """
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.connectors.env_to_module import FlattenObservations
    from ray.rllib.env.multi_agent_env_runner import MultiAgentEnvRunner
    from ray.tune.registry import register_env

    register_env("soc_catch_stock", lambda cfg: ParallelPettingZooEnv(catch_v0.parallel_env(size=10)))
    config = (
        PPOConfig()
        .environment("soc_catch_stock")
        .multi_agent(policies={"high", "low"}, policy_mapping_fn=group_of)
        .env_runners(num_env_runners=0, env_to_module_connector=lambda *a, **k: FlattenObservations(multi_agent=True))
        .learners(num_learners=0)
        .training(train_batch_size_per_learner=200, minibatch_size=100, num_epochs=1)
    )
    runner = MultiAgentEnvRunner(config=config)
    episodes = runner.sample(num_timesteps=200)
    assert sum(e.is_done for e in episodes) >= 20  # 9-step episodes
    group = config.build_learner_group(env=runner.env.unwrapped, spaces=runner.get_spaces())
    results = group.update(episodes=episodes, timesteps={"num_env_steps_sampled_lifetime": 200})
    results = results[0] if isinstance(results, list) else results
    assert {"high", "low"} <= set(results)


def seeded_pac_boy():
    """A Pac-Boy env whose stream is seeded, so the wrapper's own unseeded reset() is reproducible."""
    par = pac_boy_v0.parallel_env(obs_type="one_hot", max_cycles=30)
    par.reset(seed=0)
    return par


def test_pac_boy_spaces_come_from_the_first_reset_only():
    env = ParallelPettingZooEnv(seeded_pac_boy())
    first = set(env.observation_space.spaces)
    assert len(first) < 77 and set(env.possible_agents) == first  # about half of the 75 fruit agents
    later = set(env.reset(seed=1)[0])
    assert later - first  # live agents that have no space and are not possible agents


def test_pac_boy_fails_rllibs_env_check():
    """RLlib's EnvRunner runs this check when it makes the env: the second reset has unknown agents."""
    env = ParallelPettingZooEnv(seeded_pac_boy())
    with pytest.raises(ValueError, match="agent_ids that are not the names of the agents"):
        check_multiagent_environments(env)


@pytest.mark.parametrize("make", [lambda: catch_v0.parallel_env(size=8, max_cycles=5), seeded_pac_boy])
def test_all_flags_are_right_for_our_envs(make):
    """The stock ``__all__`` is all(terminateds) / all(truncateds): every agent of our last steps agrees."""
    par = make()
    env = ParallelPettingZooEnv(par)
    rng = np.random.default_rng(1)
    for seed in range(4):
        env.reset(seed=seed)
        while par.agents:
            _, _, terms, truncs, _ = env.step({a: int(rng.integers(par.action_space(a).n)) for a in par.agents})
            assert (terms["__all__"] or truncs["__all__"]) == (not par.agents)


def test_render_passes_an_argument_pettingzoo_does_not_take():
    env = ParallelPettingZooEnv(catch_v0.parallel_env(size=6, render_mode="ansi"))
    with pytest.raises(TypeError, match="positional argument"):
        env.render()
    assert isinstance(env.par_env.render(), str)  # the env itself renders
