"""Parallel-env wrappers that let generic MARL libraries drive our strict envs (numpy + PettingZoo only).

Our envs reject an action for an agent that is not live (a Pac-Boy fruit agent whose fruit
was eaten) and give different info keys at reset and at a step (Catch's ``high_0`` has
only ``decision_step`` at reset). Libraries that keep a fixed tensor per agent group,
such as TorchRL's ``PettingZooWrapper``, send an action for *every* possible agent and
build their info specs from the reset infos. These wrappers bridge the two:

- :class:`LiveActionsOnly`: drops actions of agents that are not in ``env.agents``
  (unknown agent names still raise ``ValueError``).
- :class:`PadReset`: at reset, gives every possible agent an observation and an info
  (a filler for agents that are not live), for libraries that read every agent once.
- :class:`FixedInfoKeys`: gives each agent exactly the info keys you choose, at reset
  and at every step, filled with a default where the env gave none.

Example:
    >>> from soc_envs import catch_v0
    >>> env = FixedInfoKeys(LiveActionsOnly(catch_v0.parallel_env()), {"high_0": {"decision_step": False}})
    >>> _, infos = env.reset(seed=0)
    >>> infos
    {'high_0': {'decision_step': True}, 'low_0': {}}
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv


class _ParallelWrapper(ParallelEnv):
    """Forwards everything to ``env``; subclasses override ``reset`` / ``step``."""

    def __init__(self, env: ParallelEnv) -> None:
        if not isinstance(env, ParallelEnv):
            raise TypeError(f"expected a PettingZoo ParallelEnv, got {type(env).__name__}")
        self.env = env
        self.metadata = env.metadata
        self.possible_agents = list(env.possible_agents)
        self.render_mode = getattr(env, "render_mode", None)

    @property
    def agents(self) -> list[str]:  # type: ignore[override]
        """The live agents of the wrapped env."""
        return self.env.agents

    @property
    def unwrapped(self) -> ParallelEnv:
        """The innermost env."""
        return self.env.unwrapped

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self.env, name)

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Reset the wrapped env."""
        return self.env.reset(seed=seed, options=options)

    def step(self, actions: dict) -> tuple[dict, dict, dict, dict, dict]:
        """Step the wrapped env."""
        return self.env.step(actions)

    def observation_space(self, agent: str) -> spaces.Space:
        """The wrapped env's observation space of ``agent``."""
        return self.env.observation_space(agent)

    def action_space(self, agent: str) -> spaces.Space:
        """The wrapped env's action space of ``agent``."""
        return self.env.action_space(agent)

    def state(self) -> Any:
        """The wrapped env's global state."""
        return self.env.state()

    def render(self) -> Any:
        """The wrapped env's frame."""
        return self.env.render()

    def close(self) -> None:
        """Close the wrapped env."""
        self.env.close()


class LiveActionsOnly(_ParallelWrapper):
    """Pass on only the actions of live agents; actions of finished agents are dropped.

    Raises:
        TypeError: ``actions`` is not a dict.
        ValueError: a key is not one of ``possible_agents`` (a typo, not a finished agent).
    """

    def step(self, actions: dict) -> tuple[dict, dict, dict, dict, dict]:
        """Step with ``{agent: action}`` restricted to ``env.agents``."""
        if not isinstance(actions, dict):
            raise TypeError(f"step() takes a dict of actions keyed by agent, got {type(actions).__name__}")
        unknown = [a for a in actions if a not in self.possible_agents]
        if unknown:
            raise ValueError(f"unknown agents {unknown[:3]}; possible agents start with {self.possible_agents[:3]}")
        live = set(self.env.agents)
        return self.env.step({a: act for a, act in actions.items() if a in live})


def filler_observation(space: spaces.Space) -> Any:
    """The observation given to a not-live agent by :class:`PadReset`: the space's lowest value.

    ``Discrete``: ``int64`` 0-d array of ``start``; ``MultiDiscrete``: ``start`` (zeros);
    ``Box``: zeros clipped into the bounds, of the space's dtype and shape.

    Raises:
        TypeError: another kind of space.
    """
    if isinstance(space, spaces.Discrete):
        return np.array(space.start, dtype=np.int64)
    if isinstance(space, spaces.MultiDiscrete):
        return np.array(space.start, dtype=space.dtype)
    if isinstance(space, spaces.Box):
        return np.clip(np.zeros(space.shape), space.low, space.high).astype(space.dtype)
    raise TypeError(f"no filler observation for {space!r}")


class PadReset(_ParallelWrapper):
    """At reset, every possible agent gets an observation and an info, live or not.

    Agents that are not live (``env.agents`` is unchanged) get
    :func:`filler_observation` and ``{}``; a library that keeps a mask of live agents
    (TorchRL's ``use_mask=True``) then ignores them. Steps are passed through unchanged.
    """

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Reset; observations and infos cover ``possible_agents``."""
        observations, infos = self.env.reset(seed=seed, options=options)
        padded_obs = {
            agent: observations[agent] if agent in observations else filler_observation(self.observation_space(agent))
            for agent in self.possible_agents
        }
        return padded_obs, {agent: infos.get(agent, {}) for agent in self.possible_agents}


class FixedInfoKeys(_ParallelWrapper):
    """Every info dict has exactly the chosen keys, at reset and at every step.

    Args:
        env: the parallel env.
        keys: ``{agent: {info key: default}}``; an agent missing from ``keys`` gets ``{}``.
            The default (a number or bool) fills the key whenever the env's info lacks it
            (e.g. ``flat_reward`` at reset). Keys the env gives but ``keys`` does not name
            are dropped, so the info's structure never changes.

    Raises:
        TypeError: ``keys`` is not a mapping of mappings.
        ValueError: ``keys`` names an agent that is not a possible agent.
    """

    def __init__(self, env: ParallelEnv, keys: Mapping[str, Mapping[str, Any]]) -> None:
        super().__init__(env)
        if not isinstance(keys, Mapping) or not all(isinstance(v, Mapping) for v in keys.values()):
            raise TypeError("keys must map agent names to {info key: default} mappings")
        unknown = [a for a in keys if a not in self.possible_agents]
        if unknown:
            raise ValueError(f"keys names unknown agents {unknown[:3]}")
        self.keys = {agent: dict(defaults) for agent, defaults in keys.items()}

    def _fix(self, infos: dict) -> dict:
        return {
            agent: {key: info.get(key, default) for key, default in self.keys.get(agent, {}).items()}
            for agent, info in infos.items()
        }

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Reset; the infos carry the chosen keys."""
        observations, infos = self.env.reset(seed=seed, options=options)
        return observations, self._fix(infos)

    def step(self, actions: dict) -> tuple[dict, dict, dict, dict, dict]:
        """Step; the infos carry the chosen keys."""
        *out, infos = self.env.step(actions)
        return (*out, self._fix(infos))
