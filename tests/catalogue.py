"""One catalogue of the env configurations the env tests run on, by name and tag.

Every configuration any env test file uses lives here once; a file picks its subset by
tag (``select("kit")``: PettingZoo's test kit) or by name (``get("catch-24")``). An entry
builds its kwargs afresh on every call, so stateful aggregator objects (their epsilon
stream) are never shared between two envs.

Tags, one per suite that runs a configuration:

- ``kit``: PettingZoo's API, seed and state tests (test_pettingzoo_kit.py);
- ``determinism``: seeded whole-episode determinism (test_determinism.py);
- ``invariants``: the per-step invariants of Catch and Pac-Boy (test_invariants.py);
- ``rllib``: the RLlib MultiAgentEnv adapter's contract (test_multi_agent_contract.py);
- ``torchrl``: TorchRL's ``check_env_specs`` (test_torchrl.py);
- ``vector``: vector envs against single envs (test_vector.py; plain kwargs only);
- ``q_values``: Pac-Boy's flat action is the aggregate of Q-values (test_aggregators.py);
- ``vote``: Pac-Boy's unanimous vote is the flat action (test_aggregators.py);
- ``ties``: seeded tie-breaking through the env (test_aggregators.py);
- ``default_bbox``: the low agent's default box side (test_spaces.py);
- ``render``: every render mode (test_render.py).

Flat Gymnasium views are in :data:`FLAT` (tag ``check``: Gymnasium's and SB3's checkers,
``render``: rendered frames).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType, ModuleType
from typing import Any

import pytest

from soc_envs import catch_v0, falling_fruit_v0, fruit_collection_v0, pac_boy_v0
from soc_envs.aggregators import ActionProduct, MajorityVote, MaxQ, Projection, SumQ

MODULES: dict[str, ModuleType] = {
    "catch": catch_v0,
    "pac_boy": pac_boy_v0,
    "fruit_collection": fruit_collection_v0,
    "falling_fruit": falling_fruit_v0,
}


@dataclass(frozen=True)
class EnvConfig:
    """A named configuration of one of the PettingZoo envs.

    Attributes:
        name: unique in the catalogue (the pytest id).
        env: ``"catch"``, ``"pac_boy"``, ``"fruit_collection"`` or ``"falling_fruit"``.
        plain: the constructor's keyword arguments that are plain values.
        fresh_aggregator: None, or a factory of the aggregator object (a new one per env:
            it holds its epsilon stream); an aggregator given by name is in ``plain``.
        tags: the suites that run it.
    """

    name: str
    env: str
    plain: Mapping[str, Any] = field(default_factory=dict)
    fresh_aggregator: Callable[[], Any] | None = None
    tags: frozenset[str] = frozenset()

    @property
    def module(self) -> ModuleType:
        """The env's module (``catch_v0``, ...)."""
        return MODULES[self.env]

    def kwargs(self, **extra: Any) -> dict[str, Any]:
        """Fresh constructor keyword arguments (a new aggregator object), updated with ``extra``."""
        kwargs = dict(self.plain)
        if self.fresh_aggregator is not None:
            kwargs["aggregator"] = self.fresh_aggregator()
        kwargs.update(extra)
        return kwargs

    def parallel_env(self, **extra: Any) -> Any:
        """A new parallel env of this configuration (``extra``: e.g. ``render_mode``)."""
        return self.module.parallel_env(**self.kwargs(**extra))

    def env_fn(self, **extra: Any) -> Any:
        """A new AEC env of this configuration."""
        return self.module.env(**self.kwargs(**extra))


@dataclass(frozen=True)
class FlatConfig:
    """A named configuration of a flat Gymnasium view (``gymnasium.make(gym_id, **kwargs)``)."""

    name: str
    gym_id: str
    plain: Mapping[str, Any] = field(default_factory=dict)
    tags: frozenset[str] = frozenset()

    def kwargs(self, **extra: Any) -> dict[str, Any]:
        """The ``gymnasium.make`` keyword arguments, updated with ``extra``."""
        return {**self.plain, **extra}


def _env(name: str, env: str, tags: str, fresh: Callable[[], Any] | None = None, **plain: Any) -> EnvConfig:
    """``fresh``: a factory of the aggregator object; an aggregator given by name is a plain ``aggregator=``."""
    return EnvConfig(name, env, MappingProxyType(plain), fresh, frozenset(tags.split()))


_CONFIGS = [
    # -- Catch (default: the paper's 24 x 24, asi 2, comm_reward 0.1, bbox 15) -----------------
    _env("catch-24", "catch", "kit determinism invariants default_bbox render"),
    _env("catch-5-bbox5", "catch", "kit invariants", size=5, bbox=5),
    _env("catch-5", "catch", "default_bbox", size=5),
    _env("catch-6", "catch", "invariants", size=6),  # bbox 6: the whole screen
    _env("catch-6-bbox5", "catch", "invariants render", size=6, bbox=5),
    _env("catch-6-bbox5-max", "catch", "ties", size=6, bbox=5, aggregator="max"),
    _env("catch-8-asi2", "catch", "vector invariants", size=8, asi=2),
    _env("catch-10", "catch", "torchrl invariants", size=10),
    _env("catch-10-asi3", "catch", "rllib invariants", size=10, asi=3),
    _env("catch-10-asi2-4-cycles", "catch", "rllib invariants", size=10, asi=2, max_cycles=4),
    _env("catch-10-penalty-asi1", "catch", "torchrl invariants", size=10, comm_penalty=0.01, asi=1),
    _env("catch-14", "catch", "default_bbox", size=14),
    _env("catch-15", "catch", "default_bbox", size=15),
    _env("catch-24-penalty-asi1", "catch", "kit vector invariants", comm_penalty=0.01, asi=1),
    _env("catch-24-sum", "catch", "kit invariants", aggregator="sum"),
    _env("catch-24-majority-vote", "catch", "invariants", aggregator="majority_vote"),
    _env("catch-24-epsilon", "catch", "determinism invariants", lambda: Projection(epsilon=0.2)),
    _env("catch-24-sum-epsilon", "catch", "determinism invariants", lambda: SumQ(epsilon=0.2)),
    _env("catch-30-bbox9", "catch", "invariants", size=30, bbox=9),
    _env("catch-48", "catch", "kit", size=48),
    _env("catch-84", "catch", "determinism default_bbox", size=84),
    _env("catch-84-asi4", "catch", "kit", size=84, asi=4),
    _env(
        "catch-84-penalty-asi1-epsilon",
        "catch",
        "determinism",
        lambda: Projection(epsilon=0.2),
        size=84,
        asi=1,
        comm_penalty=0.01,
    ),
    # -- Pac-Boy (default: index observations, majority vote, 300 steps) ------------------------
    _env("pac-boy", "pac_boy", "kit determinism invariants vote render"),
    _env("pac-boy-one-hot", "pac_boy", "kit determinism invariants vote", obs_type="one_hot"),
    _env("pac-boy-vote", "pac_boy", "invariants vote", aggregator="majority_vote", action_type="vote"),
    _env("pac-boy-q-values", "pac_boy", "kit invariants q_values", action_type="q_values"),
    _env("pac-boy-sum", "pac_boy", "invariants q_values", aggregator="sum"),
    _env("pac-boy-q-values-max", "pac_boy", "invariants q_values", action_type="q_values", aggregator="max"),
    _env("pac-boy-rank-vote", "pac_boy", "invariants q_values", aggregator="rank_vote"),
    _env(
        "pac-boy-q-values-generalized-mean",
        "pac_boy",
        "invariants q_values",
        action_type="q_values",
        aggregator="generalized_mean",
    ),
    _env("pac-boy-one-hot-rank-vote", "pac_boy", "kit invariants", aggregator="rank_vote", obs_type="one_hot"),
    _env("pac-boy-fruit-0.1", "pac_boy", "invariants", fruit_probability=0.1),
    _env("pac-boy-fruit-0.02", "pac_boy", "invariants", fruit_probability=0.02),
    _env("pac-boy-vote-epsilon", "pac_boy", "determinism invariants", lambda: MajorityVote(epsilon=0.2)),
    _env(
        "pac-boy-one-hot-sum-epsilon",
        "pac_boy",
        "determinism invariants",
        lambda: SumQ(epsilon=0.2),
        obs_type="one_hot",
    ),
    _env("pac-boy-15-cycles-q-values", "pac_boy", "ties invariants", action_type="q_values", max_cycles=15),
    _env("pac-boy-20-cycles", "pac_boy", "kit invariants", max_cycles=20),
    _env("pac-boy-40-cycles", "pac_boy", "rllib invariants", max_cycles=40),
    _env("pac-boy-one-hot-30-cycles", "pac_boy", "torchrl invariants", obs_type="one_hot", max_cycles=30),
    _env(
        "pac-boy-one-hot-30-cycles-q-values",
        "pac_boy",
        "torchrl invariants",
        obs_type="one_hot",
        action_type="q_values",
        max_cycles=30,
    ),
    _env("pac-boy-one-hot-60-cycles", "pac_boy", "invariants", obs_type="one_hot", max_cycles=60),
    _env("pac-boy-one-hot-80-cycles", "pac_boy", "rllib invariants", obs_type="one_hot", max_cycles=80),
    _env("pac-boy-vote-120-cycles", "pac_boy", "vector", aggregator="majority_vote", max_cycles=120),
    _env("pac-boy-sum-120-cycles", "pac_boy", "vector", aggregator="sum", max_cycles=120),
    # -- fruit collection (default: one fruit, flat-sized 10 x 10 grid, the sum of Q-values) ----
    _env("fruits", "fruit_collection", "kit"),
    _env("fruits-5", "fruit_collection", "kit determinism", num_fruits=5),
    _env("fruits-axes", "fruit_collection", "kit", decomposition="axes"),
    _env("fruits-3-vote-size4", "fruit_collection", "kit", num_fruits=3, aggregator="majority_vote", size=4),
    _env("fruits-2-no-limit", "fruit_collection", "kit", num_fruits=2, max_cycles=None),
    _env("fruits-3-max-epsilon", "fruit_collection", "determinism", lambda: MaxQ(epsilon=0.3), num_fruits=3),
    _env(
        "fruits-axes-epsilon",
        "fruit_collection",
        "determinism",
        lambda: ActionProduct((3, 3), fruit_collection_v0.AXES_TABLE, epsilon=0.3),
        decomposition="axes",
    ),
    # -- falling fruit (default: the acyclic decomposition) -------------------------------------
    _env("falling-acyclic", "falling_fruit", "kit determinism"),
    _env("falling-cyclic", "falling_fruit", "kit", decomposition="cyclic"),
    _env("falling-5x3-reach1-1-cycle", "falling_fruit", "kit", width=5, height=3, reach=1, max_cycles=1),
    _env(
        "falling-cyclic-epsilon",
        "falling_fruit",
        "determinism",
        lambda: ActionProduct((3, 3), falling_fruit_v0.FLAT_TABLE, epsilon=0.3),
        decomposition="cyclic",
    ),
]


CONFIGS: dict[str, EnvConfig] = {c.name: c for c in _CONFIGS}
"""Every PettingZoo env configuration, by name."""
assert len(CONFIGS) == len(_CONFIGS), "duplicate configuration names"

FLAT: dict[str, FlatConfig] = {
    c.name: c
    for c in (
        FlatConfig("catch-flat-24", "soc_envs/Catch-v0", MappingProxyType({}), frozenset({"check", "render"})),
        FlatConfig("catch-flat-84", "soc_envs/Catch-v0", MappingProxyType({"size": 84}), frozenset({"check"})),
        FlatConfig("pac-boy-flat", "soc_envs/PacBoy-v0", MappingProxyType({}), frozenset({"check", "render"})),
        FlatConfig(
            "pac-boy-flat-features",
            "soc_envs/PacBoy-v0",
            MappingProxyType({"obs_type": "features"}),
            frozenset({"check"}),
        ),
    )
}
"""Every flat Gymnasium view configuration, by name."""


def get(name: str) -> EnvConfig:
    """The configuration called ``name``."""
    return CONFIGS[name]


def select(tag: str, env: str | None = None) -> list[EnvConfig]:
    """The configurations tagged ``tag`` (of env ``env`` only, if given), in catalogue order."""
    found = [c for c in CONFIGS.values() if tag in c.tags and (env is None or c.env == env)]
    assert found, f"no configuration tagged {tag!r}" + (f" for {env!r}" if env else "")
    return found


def params(tag: str, env: str | None = None) -> list[Any]:
    """:func:`select` as ``pytest.param`` values with the names as ids."""
    return [pytest.param(c, id=c.name) for c in select(tag, env)]


def flat_params(tag: str) -> list[Any]:
    """The flat view configurations tagged ``tag``, as ``pytest.param`` values."""
    return [pytest.param(c, id=c.name) for c in FLAT.values() if tag in c.tags]
