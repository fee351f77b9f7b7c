"""The numpy-only wrappers that let generic MARL libraries drive our strict envs."""

from __future__ import annotations

import catalogue
import numpy as np
import pytest
from gymnasium import spaces

from soc_envs.integrations.wrappers import FixedInfoKeys, LiveActionsOnly, PadReset, filler_observation


def test_live_actions_only_drops_finished_agents():
    par = catalogue.get("pac-boy").parallel_env()
    env = LiveActionsOnly(par)
    env.reset(seed=0)
    assert env.agents is par.agents and env.possible_agents == par.possible_agents
    everyone = dict.fromkeys(env.possible_agents, 0)  # what TorchRL sends: dead agents included
    with pytest.raises(ValueError, match="not alive"):
        par.step(everyone)  # the raw env refuses
    env.step(everyone)  # the wrapper passes on only the live agents' actions
    with pytest.raises(ValueError, match="unknown"):
        env.step({**everyone, "fruit_99": 0})
    with pytest.raises(TypeError, match="dict"):
        env.step([0])


def test_pad_reset_covers_every_agent_with_a_filler():
    env = PadReset(catalogue.get("pac-boy-one-hot").parallel_env())
    observations, infos = env.reset(seed=0)
    assert list(observations) == list(infos) == env.possible_agents
    absent = [a for a in env.possible_agents if a not in env.agents]
    assert absent and all(not observations[a].any() for a in absent)
    assert all(env.observation_space(a).contains(o) for a, o in observations.items())


@pytest.mark.parametrize(
    "space",
    [spaces.Discrete(5, start=2), spaces.MultiDiscrete([3, 4]), spaces.Box(-1.0, 2.0, (3,), np.float32)],
)
def test_filler_observation_is_in_its_space(space):
    assert space.contains(filler_observation(space))


def test_filler_observation_rejects_other_spaces():
    with pytest.raises(TypeError, match="filler"):
        filler_observation(spaces.Tuple([spaces.Discrete(2)]))


def test_fixed_info_keys_same_keys_at_reset_and_step():
    env = FixedInfoKeys(
        catalogue.get("catch-6").parallel_env(), {"high_0": {"decision_step": False}, "low_0": {"flat_reward": 0.0}}
    )
    _, infos = env.reset(seed=0)
    assert infos == {"high_0": {"decision_step": True}, "low_0": {"flat_reward": 0.0}}
    _, _, _, _, infos = env.step({"high_0": 0, "low_0": 1})
    assert set(infos["high_0"]) == {"decision_step"} and set(infos["low_0"]) == {"flat_reward"}
    with pytest.raises(ValueError, match="unknown"):
        FixedInfoKeys(catalogue.get("catch-24").parallel_env(), {"ghost_0": {}})
    with pytest.raises(TypeError, match="mappings"):
        FixedInfoKeys(catalogue.get("catch-24").parallel_env(), {"high_0": 1})
    with pytest.raises(TypeError, match="ParallelEnv"):
        LiveActionsOnly(catalogue.get("catch-24").env_fn())
