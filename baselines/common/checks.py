"""Argument checks of the learners' hyper-parameters: a ``TypeError`` or ``ValueError`` naming the argument."""

from __future__ import annotations

from soc_envs.core._validate import check_float


def check_lr(name: str, value: object) -> float:
    """A learning rate in (0, 1]; TypeError / ValueError otherwise."""
    return check_float(name, value, minimum=0.0, maximum=1.0, open_minimum=True)


def check_gamma(value: object) -> float:
    """A discount in [0, 1]."""
    return check_float("gamma", value, minimum=0.0, maximum=1.0)


def check_epsilon(name: str, value: object) -> float:
    """An exploration rate in [0, 1]."""
    return check_float(name, value, minimum=0.0, maximum=1.0)
