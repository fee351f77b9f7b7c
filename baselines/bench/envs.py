"""The env of an experiment, declared once, in the one form plugin learners receive.

Every experiment of :mod:`baselines.bench.experiments` names its env as an :class:`EnvSpec`:
a PettingZoo id of the suite (``soc/catch-v0``, ``soc/pac-boy-v0``, ``soc/fruit-collection-v0``,
``soc/falling-fruit-v0``) with keyword arguments, and the Gymnasium id of its flat view
where there is one. A plugin learner whose constructor takes an ``env`` keyword gets the
experiment's spec, with a sweep method's swept parameters merged into the keyword arguments
(``comm_reward=0.1`` for that curve of the communication-reward sweep). It builds what it
needs from it:

- ``env.parallel_env()``: the SoC view, a PettingZoo ``ParallelEnv``;
- ``env.flat_env()``: the flat Gymnasium view, for a flat agent. It takes the keyword
  arguments that the flat view accepts (Catch: ``size`` and ``max_cycles``; Pac-Boy: its
  game settings). The SoC-only ones (``asi``, ``comm_reward``, ...) change nothing in the flat
  game, and are left out.

So one class runs on every experiment whose env it supports. A learner declares those with
a class attribute ``supported_envs = ("soc/catch-v0",)``, and a mismatch is an error before
anything runs (:func:`check_supported`).
"""

from __future__ import annotations

import importlib
import inspect
from dataclasses import dataclass, field
from typing import Any

PARALLEL = {
    "soc/catch-v0": "soc_envs.catch_v0",
    "soc/pac-boy-v0": "soc_envs.pac_boy_v0",
    "soc/fruit-collection-v0": "soc_envs.fruit_collection_v0",
    "soc/falling-fruit-v0": "soc_envs.falling_fruit_v0",
}
"""PettingZoo id -> module with ``parallel_env(**kwargs)`` (as :mod:`soc_envs.registration`)."""
FLAT = {"soc/catch-v0": "soc_envs.envs.flat:CatchFlatEnv", "soc/pac-boy-v0": "soc_envs.envs.flat:PacBoyFlatEnv"}
"""PettingZoo id -> its flat Gymnasium view (``soc_envs/Catch-v0``, ``soc_envs/PacBoy-v0``)."""


@dataclass(frozen=True)
class EnvSpec:
    """An env of the suite with keyword arguments (plain data: JSON-able, picklable).

    Attributes:
        id: a PettingZoo id of the suite (:data:`PARALLEL`).
        kwargs: keyword arguments of its ``parallel_env``.
    """

    id: str
    kwargs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.id not in PARALLEL:
            raise ValueError(f"unknown env id {self.id!r}; known: {sorted(PARALLEL)}")

    def with_kwargs(self, **overrides: Any) -> EnvSpec:
        """The same env with ``overrides`` merged into its keyword arguments."""
        return EnvSpec(self.id, {**self.kwargs, **overrides})

    def parallel_env(self, **overrides: Any) -> Any:
        """The SoC view: a fresh PettingZoo ``ParallelEnv``."""
        return importlib.import_module(PARALLEL[self.id]).parallel_env(**{**self.kwargs, **overrides})

    @property
    def has_flat_view(self) -> bool:
        """Whether the env has a flat Gymnasium view."""
        return self.id in FLAT

    def flat_env(self, **overrides: Any) -> Any:
        """The flat view, a fresh Gymnasium env, built from the keyword arguments it accepts.

        Raises:
            ValueError: the env has no flat view (the small examples).
        """
        if not self.has_flat_view:
            raise ValueError(f"{self.id} has no flat Gymnasium view; use parallel_env()")
        module, _, name = FLAT[self.id].partition(":")
        cls = getattr(importlib.import_module(module), name)
        accepted = inspect.signature(cls).parameters
        kwargs = {k: v for k, v in {**self.kwargs, **overrides}.items() if k in accepted and k != "config"}
        return cls(**kwargs)


def check_supported(learner: Any, env: EnvSpec, method: str) -> None:
    """Raise ``ValueError`` if ``learner`` declares ``supported_envs`` without ``env.id``."""
    supported = getattr(learner, "supported_envs", None)
    if supported is not None and env.id not in tuple(supported):
        raise ValueError(
            f"method {method!r}: its learner supports {tuple(supported)}, not this experiment's env {env.id!r}"
        )
