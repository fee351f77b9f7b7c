"""PettingZoo's own test kit on every env and configuration of ours."""

from __future__ import annotations

import functools
import types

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

CATCH_CONFIGS = [
    {},
    {"size": 5, "bbox": 5},
    {"size": 48},
    {"size": 84, "asi": 4},
    {"comm_penalty": 0.01, "asi": 1},
    {"aggregator": "sum"},
]
PAC_BOY_CONFIGS = [
    {},
    {"obs_type": "one_hot"},
    {"action_type": "q_values"},
    {"aggregator": "rank_vote", "obs_type": "one_hot"},
    {"max_cycles": 20},
]
FRUIT_COLLECTION_CONFIGS = [
    {},
    {"num_fruits": 5},
    {"decomposition": "axes"},
    {"num_fruits": 3, "aggregator": "majority_vote", "size": 4},
    {"num_fruits": 2, "max_cycles": None},
]
FALLING_FRUIT_CONFIGS = [{}, {"decomposition": "cyclic"}, {"width": 5, "height": 3, "reach": 1, "max_cycles": 1}]
CASES = (
    [(catch_v0, c) for c in CATCH_CONFIGS]
    + [(pac_boy_v0, c) for c in PAC_BOY_CONFIGS]
    + [(fruit_collection_v0, c) for c in FRUIT_COLLECTION_CONFIGS]
    + [(falling_fruit_v0, c) for c in FALLING_FRUIT_CONFIGS]
)
IDS = [f"{m.__name__.split('.')[-1]}-{c}" for m, c in CASES]


@pytest.mark.parametrize(("module", "config"), CASES, ids=IDS)
def test_parallel_api(module, config):
    parallel_api_test(module.parallel_env(**config), num_cycles=400)


@pytest.mark.parametrize(("module", "config"), CASES, ids=IDS)
def test_aec_api(module, config):
    api_test(module.env(**config), num_cycles=400)


@pytest.mark.parametrize(("module", "config"), CASES, ids=IDS)
def test_seed(module, config):
    seed_test(functools.partial(module.env, **config), num_cycles=200)
    parallel_seed_test(functools.partial(module.parallel_env, **config), num_cycles=200)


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


@pytest.mark.parametrize(("module", "config"), CASES, ids=IDS)
def test_state(module, config):
    state_test(module.env(**config), module.parallel_env(**config))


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
