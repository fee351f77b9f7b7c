"""Pac-Boy, decomposed into one agent per fruit cell and one per ghost (the paper's SoC model).

Pac-Boy moves in an 11 x 11 maze (76 open cells) eating fruit while two ghosts wander at
random. At reset each of the 75 fruit cells holds a fruit with probability 0.5. Within a
step Pac-Boy moves (a move into a wall leaves him in place), then each ghost moves to a
uniformly random legal neighbour, then contacts and the fruit are checked; a ghost is in
contact if it ends on Pac-Boy's cell or swapped cells with him. +1 per fruit eaten,
-10 per ghost in contact (a step can give -20; contacts do not end the episode).

=====================  =====================================================================
Import                 ``from soc_envs import pac_boy_v0``; ``pettingzoo.make("parallel", "soc/pac-boy-v0")``
Agents                 ``fruit_0`` .. ``fruit_74`` (fruit agent i owns open cell i, row-major), ``ghost_0``, ``ghost_1``
Live agents            a fruit agent is in ``agents`` only while its fruit is present (about 37.5 at reset); ghosts always
Flat actions           0 up, 1 down, 2 left, 3 right
Agent action           ``Discrete(4)`` vote (default, majority vote) or, with ``action_type="q_values"``, ``Box(-inf, inf, (4,), float32)`` preferences (default: their sum)
Fruit observation      Pac-Boy's cell: ``Discrete(76)`` (a 0-d int64 array) or, ``obs_type="one_hot"``, ``Box(0, 1, (76,), uint8)``
Ghost observation      (Pac-Boy cell, ghost cell): ``MultiDiscrete([76, 76])`` or one-hot of ``pac * 76 + ghost``, ``Box(0, 1, (5776,), uint8)``
Fruit reward           +1 at the step its fruit is eaten; the agent then terminates
Ghost reward           -10 at each step its ghost is in contact with Pac-Boy
State                  ``state()``: ``uint8[4, 11, 11]`` walls / ghosts / fruits / Pac-Boy (``state_space``)
Episode end            termination when the last fruit is eaten; truncation after ``max_cycles`` (300) steps
=====================  =====================================================================

The agents' rewards sum to the flat reward at every step. Every agent's step info holds
``flat_action`` and ``flat_reward``, so off-policy learners can update every agent from
the aggregator's choice (paper: "all agents learn off-policy from the action the
aggregator took"). The maze, the cell numbering and the move tables are in
:mod:`soc_envs.core.pac_boy_maze`; the batched game in :mod:`soc_envs.core.pac_boy`.

**(decided)** A reset that draws no fruit draws again, so an episode always has fruit.

Parameters
----------
obs_type : {"index", "one_hot"}, default "index"
    Local states as indices (tabular learners) or one-hot vectors.
action_type : {"vote", "q_values"} or None, default None
    What each agent submits; None: what the aggregator takes ("vote" by default).
aggregator : str or Aggregator, default majority vote / sum
    Any vote or preference aggregator of :mod:`soc_envs.aggregators` (``"rank_vote"``,
    ``"max"``, ``"generalized_mean"``, ...); ``epsilon`` adds exploration on the
    aggregate with its own seeded stream.
fruit_probability : float, default 0.5
    Chance of a fruit per fruit cell at reset, in (0, 1].
fruit_reward, ghost_reward : float, defaults 1 and -10
    The reward per fruit and per ghost contact.
max_cycles : int, default 300
    Truncation in steps.
render_mode : {None, "human", "rgb_array", "ansi"}
    ``rgb_array``: walls (blue), fruits (green), ghosts (red, pink), Pac-Boy (yellow);
    ``ansi``: ``#`` wall, ``*`` fruit, ``G`` ghost, ``P`` Pac-Boy, ``X`` a contact.

Bad input raises before any state changes: ``ValueError`` for an unknown or finished
agent (such as a fruit agent whose fruit was eaten), a missing action, an action outside
its space, a step before ``reset`` or after the episode ended, or a bad parameter;
``TypeError`` for a value of the wrong type.

Version History
---------------
- v0: first release.
"""

from __future__ import annotations

from pettingzoo import AECEnv

from soc_envs.envs.base import to_aec
from soc_envs.envs.pac_boy import PacBoyEnv

__all__ = ["PacBoyEnv", "env", "parallel_env", "raw_env"]


def parallel_env(**config: object) -> PacBoyEnv:
    """The parallel env; keyword arguments as in the module docs."""
    return PacBoyEnv(**config)


def raw_env(**config: object) -> AECEnv:
    """The AEC env without wrappers (``parallel_to_aec(parallel_env(...))``)."""
    return to_aec(PacBoyEnv(**config), checked=False)


def env(**config: object) -> AECEnv:
    """The AEC env with PettingZoo's standard wrappers and our input checks."""
    return to_aec(PacBoyEnv(**config))
