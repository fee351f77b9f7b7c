"""PettingZoo's own test kit on every env and configuration of ours."""

from __future__ import annotations

import functools
import types

import catalogue
import pettingzoo
import pytest
from pettingzoo.test import (
    api_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
    seed_test,
    state_test,
)

import soc_envs  # noqa: F401 - registers the envs
from soc_envs import catch_v0, falling_fruit_v0, fruit_collection_v0, pac_boy_v0

KIT = catalogue.params("kit")  # every env, several configurations each


@pytest.mark.parametrize("config", KIT)
def test_parallel_api(config):
    parallel_api_test(config.parallel_env(), num_cycles=400)


@pytest.mark.parametrize("config", KIT)
def test_aec_api(config):
    api_test(config.env_fn(), num_cycles=400)


@pytest.mark.parametrize("config", KIT)
def test_seed(config):
    seed_test(config.env_fn, num_cycles=200)
    parallel_seed_test(config.parallel_env, num_cycles=200)


@pytest.mark.parametrize("module", [catch_v0, pac_boy_v0, fruit_collection_v0, falling_fruit_v0])
def test_render(module):
    render_test(module.env)


def test_max_cycles_catch():
    max_cycles_test(catch_v0)


def test_max_cycles_pac_boy_with_every_fruit():
    # max_cycles_test takes the median step count over possible_agents, so it needs
    # (almost) every fruit agent present: with fruit_probability=1 all 75 are, and at
    # most 4 leave in the 4 steps of the test.
    full = types.SimpleNamespace(
        parallel_env=functools.partial(pac_boy_v0.parallel_env, fruit_probability=1.0),
        env=functools.partial(pac_boy_v0.env, fruit_probability=1.0),
    )
    max_cycles_test(full)


def test_max_cycles_falling_fruit():
    max_cycles_test(falling_fruit_v0)


def test_max_cycles_fruit_collection_with_many_fruits():
    # as for Pac-Boy: the median step count over possible_agents needs most fruit agents alive after 4 steps
    many = types.SimpleNamespace(
        parallel_env=functools.partial(fruit_collection_v0.parallel_env, num_fruits=20),
        env=functools.partial(fruit_collection_v0.env, num_fruits=20),
    )
    max_cycles_test(many)


@pytest.mark.parametrize("config", KIT)
def test_state(config):
    state_test(config.env_fn(), config.parallel_env())


@pytest.mark.parametrize(
    ("env_id", "module"),
    [
        ("soc/catch-v0", catch_v0),
        ("soc/pac-boy-v0", pac_boy_v0),
        ("soc/fruit-collection-v0", fruit_collection_v0),
        ("soc/falling-fruit-v0", falling_fruit_v0),
    ],
)
def test_registry(env_id, module):
    par = pettingzoo.make("parallel", env_id)
    assert isinstance(par, module.parallel_env().__class__)
    aec = pettingzoo.make("aec", env_id)
    aec.reset(seed=0)
    assert aec.possible_agents == module.parallel_env().possible_agents
    # an unversioned id resolves to the latest version, and kwargs pass through
    assert pettingzoo.make("parallel", env_id.rsplit("-v", 1)[0], max_cycles=7).max_cycles == 7


def test_catch_metadata_carries_the_paper_discounts():
    env = catch_v0.parallel_env()
    assert env.metadata["discounts"] == {"high_0": 0.99, "low_0": 0.65}
    assert env.metadata["name"] == "catch_v0"
    assert catch_v0.parallel_env(low_gamma=0.5).metadata["discounts"]["low_0"] == 0.5
