"""TorchRL: our parallel envs as ``torchrl.envs.PettingZooWrapper`` envs (needs ``soc-envs[torchrl]``).

:func:`make_torchrl_env` wraps a parallel env the way a varying agent set needs:

- ``use_mask=True``: every group keeps a fixed agent axis and a ``(group, "mask")``
  ``bool[n_agents]`` entry that is True for live agents (Pac-Boy's fruit agents come and go).
- ``done_on_any=False``: the episode is done when every agent is done, not when the
  first fruit is eaten (TorchRL's default would reset Pac-Boy at its first fruit).
- ``categorical_actions=True``: ``Discrete`` actions are integer tensors.
- :class:`~soc_envs.integrations.wrappers.LiveActionsOnly` underneath, because the
  wrapper sends an action for every agent of a group, dead ones included, and our envs
  reject those; :class:`~soc_envs.integrations.wrappers.PadReset`, because at reset it
  reads an observation and an info of every possible agent (a Pac-Boy episode starts
  with about half of its fruit agents); :class:`~soc_envs.integrations.wrappers.FixedInfoKeys`,
  because it builds its info spec from the reset infos and fails on keys that appear later.

Groups follow TorchRL's default (agent-name prefix): Catch ``{"high": ["high_0"], "low":
["low_0"]}``; Pac-Boy ``{"fruit": [fruit_0 .. fruit_74], "ghost": [ghost_0, ghost_1]}``.
Shapes, with the tensordict's batch size ``[]``: ``("low", "observation")``
``uint8[1, bbox**2 + M]``, ``("high", "observation")`` ``uint8[1, 1, N, N]``,
``("fruit", "observation")`` ``uint8[75, 76]`` and ``("ghost", "observation")``
``uint8[2, 5776]`` (Pac-Boy needs ``obs_type="one_hot"``: TorchRL one-hot encodes
``Discrete`` observations and leaves finished agents' rows all zero, outside its own
spec, so :func:`make_torchrl_env` refuses them); each group's ``reward`` / ``done`` / ``terminated`` /
``truncated`` are ``[n_agents, 1]`` and its ``action`` ``int64[n_agents]``.

Example:
    >>> from torchrl.envs.utils import check_env_specs
    >>> from soc_envs import pac_boy_v0
    >>> env = make_torchrl_env(pac_boy_v0.parallel_env(obs_type="one_hot"), seed=0)
    >>> check_env_specs(env)
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import Any

from gymnasium import spaces
from pettingzoo import ParallelEnv
from torchrl.envs import PettingZooWrapper

from soc_envs.integrations.wrappers import FixedInfoKeys, LiveActionsOnly, PadReset

DISCRETE_SPACES = (spaces.Discrete, spaces.MultiDiscrete)

INFO_KEYS: dict[str, dict[str, dict[str, Any]]] = {
    "catch_v0": {
        "high_0": {"decision_step": False, "interval_end": False, "interval_reward": 0.0, "interval_length": 0},
        "low_0": {"flat_reward": 0.0},
    },
    "pac_boy_v0": {},
}
"""Default per-env info keys (by ``metadata["name"]``) kept in the tensordict, with their reset defaults."""


def make_torchrl_env(
    env: ParallelEnv,
    info_keys: Mapping[str, Mapping[str, Any]] | None = None,
    seed: int | None = None,
    device: str = "cpu",
    **kwargs: Any,
) -> PettingZooWrapper:
    """Wrap a parallel env of ours (or any with a varying agent set) for TorchRL.

    Args:
        env: a PettingZoo ``ParallelEnv`` (e.g. ``pac_boy_v0.parallel_env()``).
        info_keys: ``{agent: {key: default}}``: the info entries to keep (see
            :class:`~soc_envs.integrations.wrappers.FixedInfoKeys`); None: the
            :data:`INFO_KEYS` preset for our envs, no infos for other envs.
        seed: passed to the wrapper, which resets the env with it once at construction.
        device: the torch device of the tensordicts.
        **kwargs: more ``PettingZooWrapper`` arguments (e.g. ``group_map``); ``use_mask``,
            ``done_on_any`` and ``categorical_actions`` are fixed by this function.

    Returns:
        The TorchRL env, batch size ``[]``.

    Raises:
        TypeError: ``env`` is not a ``ParallelEnv``.
        ValueError: ``kwargs`` tries to change one of the fixed arguments, or an agent has a
            ``Discrete`` / ``MultiDiscrete`` observation space (see the error message).
    """
    if not isinstance(env, ParallelEnv):
        raise TypeError(f"make_torchrl_env takes a PettingZoo ParallelEnv, got {type(env).__name__}")
    fixed = {"use_mask": True, "done_on_any": False, "categorical_actions": True}
    clash = [k for k in fixed if k in kwargs and kwargs[k] != fixed[k]]
    if clash:
        raise ValueError(f"{clash} must keep their values {[fixed[k] for k in clash]} for a varying agent set")
    kwargs = {**kwargs, **fixed}
    discrete = [a for a in env.possible_agents if isinstance(env.observation_space(a), DISCRETE_SPACES)]
    if discrete:
        raise ValueError(
            f"{discrete[:3]} have Discrete / MultiDiscrete observations: TorchRL one-hot encodes them and leaves "
            "finished agents' entries all zero, which fails its own spec check; use Box observations "
            "(Pac-Boy: obs_type='one_hot')"
        )
    if info_keys is None:
        info_keys = INFO_KEYS.get(env.metadata.get("name"), {})
    wrapped = FixedInfoKeys(PadReset(LiveActionsOnly(env)), info_keys)
    with warnings.catch_warnings():
        # TorchRL warns that it is tested with PettingZoo 1.24.3; 1.27 works (tests/test_torchrl.py)
        warnings.filterwarnings("ignore", message="PettingZoo in TorchRL is tested", category=UserWarning)
        return PettingZooWrapper(env=wrapped, seed=seed, device=device, **kwargs)
