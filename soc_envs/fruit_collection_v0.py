"""Fruit collection, decomposed per fruit or per axis (the paper's first motivating example).

A robot on an N x N grid (x = column, y = row, (0, 0) top left) must eat ``num_fruits``
fruits as quickly as possible. The flat task has 9 actions, the 8 directional moves and
a no-op, and reward +1 only at the step that eats the last fruit (then the episode
terminates). Flat action ``a`` moves the robot by ``(a % 3 - 1, a // 3 - 1)`` cells:
0 north-west, 1 north, 2 north-east, 3 west, 4 no-op, 5 east, 6 south-west, 7 south,
8 south-east; moves off the grid are clipped. The fruit on the robot's new cell is eaten.

=====================  =====================================================================
Import                 ``from soc_envs import fruit_collection_v0``; ``pettingzoo.make("parallel", "soc/fruit-collection-v0")``
Agents, ``per_fruit``  ``fruit_0`` .. ``fruit_{n-1}``; ``fruit_j`` leaves when its fruit is eaten
Agents, ``axes``       ``horizontal_0``, ``vertical_0`` (``num_fruits=1`` only; both present for the whole episode)
fruit_j observation    ``MultiDiscrete([N, N, N, N])``: robot x, robot y, fruit j x, fruit j y
fruit_j action         what the aggregator takes over the 9 flat actions: ``Box(9)`` Q-values for the default ``sum``, ``Discrete(9)`` for a vote
fruit_j reward         +1 at the step its fruit is eaten, else 0
horizontal_0           observation ``MultiDiscrete([N, N])`` (robot x, fruit x); action ``Discrete(3)`` west / no-op / east; reward +1 at every step after which robot x = fruit x
vertical_0             observation ``MultiDiscrete([N, N])`` (robot y, fruit y); action ``Discrete(3)`` north / no-op / south; reward +1 at every step after which robot y = fruit y
Flat action (axes)     ``AXES_TABLE[h, v] = 3 v + h`` through an ``ActionProduct`` aggregator: the product of the two partial actions
Episode end            every agent terminates when the last fruit is eaten; ``max_cycles`` (default 100) truncates
State                  ``state()``: ``uint8[2, N, N]``, the robot and the fruits left (``state_space``)
Dependency graph       ``env.dependency_graph()``: independent for both decompositions
=====================  =====================================================================

**Decided** (the paper is silent): the robot starts on a uniformly random cell and the
fruits on distinct uniformly random cells other than the robot's; truncation after 100
steps; the axes agents' alignment reward is paid at every step (so staying aligned is
their unique best move). The axes agents' local MDPs have no terminal state: the end of
the flat episode (the fruit eaten) is, for them, a time limit, and a learner should
bootstrap through it (the tabular learner of :mod:`baselines.tabular.small_examples` does).

**Why independent.** A ``fruit_j`` agent is an ensemble agent: it learns Q over the flat
actions, off-policy from the action the aggregator took, so the other agents' choices
do not change its dynamics (paper, "SoC for Ensemble RL"). Each axes agent sees only
its own axis, which only its own partial action moves (paper, "Independent agents").

Every agent's step info carries ``flat_action`` and ``flat_reward``.

Parameters
----------
num_fruits : int, default 1
    n, the number of fruits (1 <= n < N * N).
decomposition : {"per_fruit", "axes"}, default "per_fruit"
    ``axes`` needs ``num_fruits=1``.
size : int, default 10
    N, the grid side in cells (>= 2).
max_cycles : int or None, default 100
    Truncate after this many steps (None: never).
aggregator : str or Aggregator, default "sum" (per_fruit) / ActionProduct (axes)
    ``per_fruit``: any vote or preference aggregator of :mod:`soc_envs.aggregators`
    (``"max"`` is the paper's "greedy" choice: go for the most valuable fruit);
    ``axes``: an ``ActionProduct((3, 3), AXES_TABLE, epsilon=...)``.
render_mode : {None, "human", "rgb_array", "ansi"}
    ``rgb_array``: robot (yellow), fruits (green). ``human`` needs pygame.

Bad input raises before any state changes: ``ValueError`` for an unknown or finished
agent, a missing action, an action outside its space, a step before ``reset`` or after
the episode ended, or a bad parameter; ``TypeError`` for a value of the wrong type.

Version History
---------------
- v0: first release.
"""

from __future__ import annotations

from pettingzoo import AECEnv

from soc_envs.core.fruit_collection import AXES_TABLE
from soc_envs.envs.base import to_aec
from soc_envs.envs.fruit_collection import FruitCollectionEnv

__all__ = ["AXES_TABLE", "FruitCollectionEnv", "env", "parallel_env", "raw_env"]


def parallel_env(**config: object) -> FruitCollectionEnv:
    """The parallel env; keyword arguments as in the module docs."""
    return FruitCollectionEnv(**config)


def raw_env(**config: object) -> AECEnv:
    """The AEC env without wrappers (``parallel_to_aec(parallel_env(...))``)."""
    return to_aec(FruitCollectionEnv(**config), checked=False)


def env(**config: object) -> AECEnv:
    """The AEC env with PettingZoo's standard wrappers and our input checks."""
    return to_aec(FruitCollectionEnv(**config))
