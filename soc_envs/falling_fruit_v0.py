"""Falling fruit, decomposed into a body agent and an arm agent (the paper's acyclic and cyclic examples).

A fruit falls one row per step from a random column of the top row of a W x H grid. On
the bottom row a robot's body moves left / no-op / right; a basket on an arm sits up to
``reach`` cells left or right of the body and moves left / no-op / right relative to it.
The flat task has the 9 product actions ``3 * body + arm`` and reward +1 when the fruit
lands in the basket (a catch), else 0. Within a step the body moves, then the arm, then
the fruit falls; the episode ends when the fruit reaches the bottom row (H - 1 steps).

=====================  =====================================================================
Import                 ``from soc_envs import falling_fruit_v0``; ``pettingzoo.make("parallel", "soc/falling-fruit-v0")``
Agents                 ``body_0``, ``arm_0`` (both present for the whole episode)
Actions                ``Discrete(3)`` each: 0 left, 1 no-op, 2 right; flat action ``FLAT_TABLE[body, arm] = 3 body + arm`` (``ActionProduct``)
Observations           ``MultiDiscrete``: (fruit x, fruit y, body x, basket x); in ``acyclic`` the body agent sees only (fruit x, fruit y, body x)
acyclic rewards        body_0: +1 at every step after which body x = fruit x; arm_0: +1 on a catch
cyclic rewards         body_0: +1 on a catch; arm_0: +1 at every step after which basket x = fruit x
Episode end            both terminate when the fruit reaches the bottom row; ``max_cycles`` truncates earlier
State                  ``state()``: ``uint8[3, H, W]``, fruit, body and basket channels (``state_space``)
Dependency graph       ``env.dependency_graph()``: ``acyclic``: arm_0 depends on body_0; ``cyclic``: each on the other
=====================  =====================================================================

**The arm** (decided): ``offset = basket x - body x`` stays in ``[-reach, reach]`` and the
basket always stays on the grid: after the body moves, the offset is clipped to
``[max(-reach, -body x), min(reach, W - 1 - body x)]`` (the arm folds in at the walls),
so (body x, basket x) is Markov. The body starts on a uniformly random column with the
basket on it. **Decided** as well: W = H = 10, reach 2 (configurable); the alignment
rewards ("+1 if body x = fruit x") are paid at every step, not only at the landing.

**Why these graphs** (paper, "Stability"). In ``acyclic`` the body agent's state and
reward involve only the fruit and the body, which the arm never moves: it is
independent; the arm agent sees the body, which the body agent moves: it depends on the
body agent. In ``cyclic`` both see the basket, which both move: each depends on the
other. Train acyclic agents in parallel or in the order of
``env.dependency_graph().convergence_order()``; cyclic agents have no guarantee in
parallel (``baselines.tabular.small_examples`` warns) and can use grouped coordinate descent.

Every agent's step info carries ``flat_action`` and ``flat_reward``.

Parameters
----------
decomposition : {"acyclic", "cyclic"}, default "acyclic"
width, height : int, defaults 10, 10
    W >= 2 columns and H >= 2 rows.
reach : int, default 2
    How far the basket can be from the body, in cells (0 <= reach < W).
max_cycles : int or None, default None
    Truncate after this many steps.
aggregator : ActionProduct, default ``ActionProduct((3, 3), FLAT_TABLE)``
    Give ``ActionProduct((3, 3), FLAT_TABLE, epsilon=0.1)`` for exploration with its own seeded stream.
render_mode : {None, "human", "rgb_array", "ansi"}
    ``rgb_array``: fruit (orange), body (white), basket (green). ``human`` needs pygame.

Bad input raises before any state changes: ``ValueError`` for an unknown agent, a
missing action, an action outside its space, a step before ``reset`` or after the
episode ended, or a bad parameter; ``TypeError`` for a value of the wrong type.

Version History
---------------
- v0: first release.
"""

from __future__ import annotations

from pettingzoo import AECEnv

from soc_envs.core.falling_fruit import FLAT_TABLE
from soc_envs.envs.base import to_aec
from soc_envs.envs.falling_fruit import FallingFruitEnv

__all__ = ["FLAT_TABLE", "FallingFruitEnv", "env", "parallel_env", "raw_env"]


def parallel_env(**config: object) -> FallingFruitEnv:
    """The parallel env; keyword arguments as in the module docs."""
    return FallingFruitEnv(**config)


def raw_env(**config: object) -> AECEnv:
    """The AEC env without wrappers (``parallel_to_aec(parallel_env(...))``)."""
    return to_aec(FallingFruitEnv(**config), checked=False)


def env(**config: object) -> AECEnv:
    """The AEC env with PettingZoo's standard wrappers and our input checks."""
    return to_aec(FallingFruitEnv(**config))
