"""Learner names used by the experiments, imported lazily (``soc-bench list`` needs no torch)."""

from __future__ import annotations

import importlib
from typing import Any

from baselines.common.learner import Learner

LEARNERS: dict[str, str] = {
    "soc_tabular": "baselines.tabular.soc_pac_boy:SoCTabularPacBoy",
    "linear": "baselines.linear.pac_boy:LinearQPacBoy",
    "linear_catch": "baselines.linear.catch:LinearQCatch",
    "dqn_clipped": "baselines.sb3.dqn:SB3DQNLearner",
    "dqn_scaled": "baselines.sb3.dqn:SB3DQNLearner",
    "soc_dqn": "baselines.dqn.catch:SoCDQNCatch",
    "flat_dqn": "baselines.dqn.catch:FlatDQNCatch",
    "flat_dqn_seeds": "baselines.dqn.stacked.learner:FlatDQNCatchSeeds",
    "fruit_q": "baselines.tabular.small_examples:FruitCollectionQ",
    "falling_fruit_q": "baselines.tabular.small_examples:FallingFruitQ",
}
"""Learner name -> ``module:Class``."""

TORCH_LEARNERS = {"dqn_clipped", "dqn_scaled", "soc_dqn", "flat_dqn", "flat_dqn_seeds"}
"""Learners that take a ``device`` argument."""


def learner_class(name: str) -> type[Learner]:
    """The class registered under ``name`` (imported on first use)."""
    if name not in LEARNERS:
        raise ValueError(f"unknown learner {name!r}; known: {sorted(LEARNERS)}")
    module, _, attribute = LEARNERS[name].partition(":")
    return getattr(importlib.import_module(module), attribute)


def build_learner(
    name: str, kwargs: dict[str, Any], seed: int, device: str = "cpu", pretrain_steps: int = 0
) -> Learner:
    """A fresh learner ``name`` with ``kwargs`` and ``seed``.

    A ``pretrain`` keyword ("ghosts", "fruits" or "both") pre-trains that group for
    ``pretrain_steps`` steps with a random behaviour policy before training starts.
    """
    kwargs = dict(kwargs)
    pretrain = kwargs.pop("pretrain", None)
    if name in ("dqn_clipped", "dqn_scaled"):
        kwargs["variant"] = name
    if name in TORCH_LEARNERS:
        kwargs["device"] = device
    learner = learner_class(name)(seed=seed, **kwargs)
    if pretrain is not None:
        learner.pretrain(pretrain, pretrain_steps)
    return learner
