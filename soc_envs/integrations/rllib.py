"""RLlib: our parallel envs as ``ray.rllib`` ``MultiAgentEnv`` s (needs ``pip install "ray[rllib]"``).

Why not RLlib's own ``ParallelPettingZooEnv``: in ray 2.60.1 it takes its agent list and
spaces from the agents present at the first reset (a Pac-Boy episode starts with about
half of its 75 fruit agents, so the others would have no spaces), and its ``__all__`` is
``all(terminateds)``, False when terminated and truncated agents mix at the last step,
so RLlib would step an env whose episode is over. :class:`SoCMultiAgentEnv` is
:class:`soc_envs.integrations.multi_agent.MultiAgentAdapter` (the contract, tested
without RLlib) on RLlib's base class.

``ray[rllib]`` pins ``gymnasium==1.2.2``; soc-envs needs only ``gymnasium>=1.0``, so both
share one environment: install ``ray[rllib]``, then ``soc-envs`` without extras (tested
that way by ``.ci/rllib``).

Example (one PPO module per agent group; see ``examples/rllib_ppo.py``):
    >>> from ray.rllib.algorithms.ppo import PPOConfig
    >>> from ray.tune.registry import register_env
    >>> register_env("soc_catch", env_creator("catch_v0"))
    >>> config = (
    ...     PPOConfig()
    ...     .environment("soc_catch", env_config={"size": 24})
    ...     .multi_agent(policies={"high", "low"}, policy_mapping_fn=policy_mapping_fn)
    ...     .env_runners(env_to_module_connector=flatten_observations)
    ... )
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

from pettingzoo import ParallelEnv
from ray.rllib.env.multi_agent_env import MultiAgentEnv

from soc_envs.integrations.multi_agent import MultiAgentAdapter, agent_group

ENV_MODULES = ("catch_v0", "pac_boy_v0")
"""The env modules :func:`env_creator` knows (``soc_envs.<name>``)."""

GROUPS = {"catch_v0": ("high", "low"), "pac_boy_v0": ("fruit", "ghost")}
"""The agent groups of each env: one RLlib module (policy) per group."""


class SoCMultiAgentEnv(MultiAgentAdapter, MultiAgentEnv):
    """RLlib ``MultiAgentEnv`` over a PettingZoo parallel env (contract: :mod:`soc_envs.integrations.multi_agent`).

    Args:
        env: the parallel env.
        float_observations: cast ``Box`` observations to float32 (RLlib's torch encoders need it).
        acts_next: ``(agent, info) -> bool``; default: unless ``info["decision_step"]`` is False.
    """

    def __init__(
        self,
        env: ParallelEnv,
        float_observations: bool = True,
        acts_next: Callable[[str, dict], bool] | None = None,
    ) -> None:
        MultiAgentAdapter.__init__(self, env, float_observations=float_observations, acts_next=acts_next)
        MultiAgentEnv.__init__(self)


def env_creator(name: str, **defaults: Any) -> Callable[[dict], SoCMultiAgentEnv]:
    """A function ``env_config -> SoCMultiAgentEnv`` for ``ray.tune.registry.register_env``.

    Args:
        name: ``"catch_v0"`` or ``"pac_boy_v0"``.
        **defaults: env keyword arguments, overridden by the ``env_config`` RLlib passes.
            Pac-Boy defaults to ``obs_type="one_hot"`` (RLlib's default encoders need
            vectors, not cell indices).

    Raises:
        ValueError: an unknown env name.
    """
    if name not in ENV_MODULES:
        raise ValueError(f"unknown env {name!r}; choose one of {ENV_MODULES}")
    if name == "pac_boy_v0":
        defaults = {"obs_type": "one_hot", **defaults}

    def create(env_config: dict | None = None) -> SoCMultiAgentEnv:
        # import here so that Ray workers import the env module themselves
        module = importlib.import_module(f"soc_envs.{name}")
        return SoCMultiAgentEnv(module.parallel_env(**{**defaults, **dict(env_config or {})}))

    return create


def flatten_observations(env: Any = None, spaces: Any = None, device: Any = None) -> Any:
    """An ``env_to_module_connector`` that flattens every agent's observation to a vector.

    RLlib's default encoders have CNN settings only for channel-last images of a few
    sizes; Catch's screen is ``[1, N, N]``, so flatten it and let the default MLP read it::

        config.env_runners(env_to_module_connector=flatten_observations)
    """
    from ray.rllib.connectors.env_to_module import FlattenObservations

    return FlattenObservations(multi_agent=True)


def policy_mapping_fn(agent_id: str, episode: Any = None, **kwargs: Any) -> str:
    """RLlib's mapping from agent to module: the agent's group (``fruit_12`` -> ``"fruit"``)."""
    return agent_group(agent_id)
