"""Space bookkeeping: defaults that follow the screen size, per-instance caches."""

from __future__ import annotations

import gc
import weakref

import catalogue
import pytest

from soc_envs import catch_v0, pac_boy_v0
from soc_envs.core.catch import CatchConfig

DEFAULT_BBOX = {5: 5, 14: 14, 15: 15, 24: 15, 84: 15}
"""Screen size -> the default box side: the paper's 15, or the whole screen when it is smaller."""


@pytest.mark.parametrize("config", catalogue.params("default_bbox"))
def test_default_bbox_is_the_papers_15_or_the_screen(config):
    size = config.kwargs().get("size", 24)
    bbox = DEFAULT_BBOX[size]
    assert "bbox" not in config.kwargs()
    assert CatchConfig(size=size).bbox == bbox
    env = config.parallel_env()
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
