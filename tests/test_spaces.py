"""Space bookkeeping: defaults that follow the screen size, per-instance caches."""

from __future__ import annotations

import gc
import weakref

import pytest

from soc_envs import catch_v0, pac_boy_v0
from soc_envs.core.catch import CatchConfig


@pytest.mark.parametrize(("size", "bbox"), [(5, 5), (14, 14), (15, 15), (24, 15), (84, 15)])
def test_default_bbox_is_the_papers_15_or_the_screen(size, bbox):
    assert CatchConfig(size=size).bbox == bbox
    env = catch_v0.parallel_env(size=size)
    assert env.observation_space("low_0").shape == (bbox * bbox + 3,)


@pytest.mark.parametrize("module", [catch_v0, pac_boy_v0])
def test_spaces_are_cached_per_instance_and_do_not_keep_envs_alive(module):
    env = module.parallel_env()
    agent = env.possible_agents[-1]
    assert env.action_space(agent) is env.action_space(agent)
    assert env.observation_space(agent) is env.observation_space(agent)
    other = module.parallel_env()
    assert other.action_space(agent) is not env.action_space(agent)
    ref = weakref.ref(env)
    del env
    gc.collect()
    assert ref() is None
