"""Catch, decomposed into a high agent and a low agent (the paper's SoC model).

A ball falls from a random column of the top row of an N x N binary screen, one row per
step; a one-pixel paddle on the bottom row must be under it when it lands. The flat task
has 3 actions (left, no-op, right) and reward +1 on a catch, -1 on a miss, 0 otherwise.
Rules as in bsuite's Catch: the paddle starts in the middle column; within a step the
paddle moves, then the ball falls; an episode is N - 1 steps.

=====================  =====================================================================
Import                 ``from soc_envs import catch_v0``; ``pettingzoo.make("parallel", "soc/catch-v0")``
Agents                 ``high_0``, ``low_0`` (both present for the whole episode)
Flat actions           0 left, 1 no-op, 2 right (the paddle moves -1, 0, +1 pixel)
high_0 observation     ``Box(0, 1, (1, N, N), uint8)``: the screen, channel first
high_0 action          ``Discrete(3)`` messages left / no-op / right (``Discrete(4)``, 3 = silent, with ``comm_penalty``)
low_0 observation      ``Box(0, 1, (bbox**2 + M,), uint8)``: the bbox x bbox box, row-major, then the one-hot message (M = 3 or 4)
low_0 action           ``Discrete(3)`` flat action (passed through by the default ``projection`` aggregator)
high_0 reward          flat reward (+1 catch, -1 miss), minus ``comm_penalty`` at each decision step with a non-silent message
low_0 reward           flat reward + ``comm_reward`` when the flat action equals the message it saw
Episode end            both agents terminate when the ball reaches the bottom row (step N - 1); ``max_cycles`` truncates
State                  ``state()``: the screen, ``uint8[1, N, N]`` (``state_space``)
Discounts (metadata)   ``metadata["discounts"] == {"high_0": 0.99, "low_0": 0.65}`` (``high_gamma``, ``low_gamma``)
=====================  =====================================================================

**The low agent's box** (decided): the bottom ``bbox`` rows, centred horizontally on the
paddle (the paddle is always at row ``bbox - 1``, column ``bbox // 2``), zero-padded off
screen; the ball appears only when it is inside.

**Messages** reach the low agent one step later: its observation at step t holds the
message of step t - 1. Before the high agent first speaks the low agent sees no-op (with
``comm_penalty``: silent). The silent message never earns the low agent a bonus.

**The action-selection interval.** The high agent decides at steps 0, asi, 2 asi, ... of
an episode; in between its message is held and the action it submits is ignored (it must
still submit one, so that a learner that knows nothing of intervals still works). Its
info tells an SMDP learner what it needs:

- ``decision_step`` (bool, also in the reset info): the action submitted with this
  observation will be used.
- ``interval_end`` (bool): an interval ended at this step (the next step is a decision
  step, or the episode ended).
- ``interval_reward`` (float): sum over the interval of ``high_gamma**k * r_high``; with
  ``interval_length`` (int) steps, the SMDP target is
  ``interval_reward + high_gamma**interval_length * max_a Q(next obs, a)``.
  Between decisions they hold the running, partial values.

Every agent's step info carries ``flat_action`` (the flat action taken) and
``flat_reward``; ``low_0``'s also ``message``, the message in its new observation. The reset
infos carry the same keys with neutral values (``flat_action`` -1: no action yet,
``flat_reward`` 0, ``interval_end`` False, ``interval_reward`` 0, ``interval_length`` 0, and
the initial message), so wrappers that read the info spec off the reset, such as TorchRL's
stock ``PettingZooWrapper``, see every key.

Parameters
----------
size : int, default 24
    N, the screen side in pixels (>= 5; the paper uses 24, 48, 84).
asi : int, default 2
    The high agent's action-selection interval, in steps (>= 1).
comm_reward : float, default 0.1
    The low agent's bonus for following the message (>= 0).
comm_penalty : float or None, default None
    None: messages left / no-op / right. A number >= 0 adds the silent message and costs
    the high agent that much per non-silent decision (the paper's penalty experiment uses asi = 1).
bbox : int or None, default None
    Side of the low agent's box (1 <= bbox <= size); None: the paper's 15 (N for N < 15).
high_gamma, low_gamma : float, defaults 0.99, 0.65
    The agents' discounts: in ``metadata["discounts"]``; ``high_gamma`` also discounts
    ``interval_reward``.
max_cycles : int or None, default None
    Truncate after this many steps.
aggregator : str or Aggregator, default "projection"
    How the low agent's output becomes the flat action (:mod:`soc_envs.aggregators`);
    e.g. ``"sum"`` makes ``low_0`` submit ``Box(3)`` Q-values. ``epsilon`` on the
    aggregator adds exploration with its own seeded stream.
render_mode : {None, "human", "rgb_array", "ansi"}
    ``rgb_array``: ball (orange), paddle (white), the low agent's box (green) and the
    current message (lit square below the screen). ``human`` needs pygame.
config : CatchConfig or None, default None
    A whole :class:`soc_envs.core.catch.CatchConfig` instead of the game keywords above
    (``ValueError`` if both are given; ``max_cycles`` sets its ``max_steps``).

State: ``env.state_dict()`` returns everything that decides the env's future as plain data
(game state, random streams, live agents, episode flags); ``env.load_state_dict(state)``
restores it in place, so the env continues bit for bit (a state of another config raises
``ValueError`` and changes nothing).

Bad input raises before any state changes: ``ValueError`` for an unknown or finished
agent, a missing action, an action outside its space, a step before ``reset`` or after
the episode ended, or a bad parameter; ``TypeError`` for a value of the wrong type.

Version History
---------------
- v0: first release.
"""

from __future__ import annotations

from pettingzoo import AECEnv

from soc_envs.envs.base import to_aec
from soc_envs.envs.catch import CatchEnv

__all__ = ["CatchEnv", "env", "parallel_env", "raw_env"]


def parallel_env(**config: object) -> CatchEnv:
    """The parallel env; keyword arguments as in the module docs."""
    return CatchEnv(**config)


def raw_env(**config: object) -> AECEnv:
    """The AEC env without wrappers (``parallel_to_aec(parallel_env(...))``)."""
    return to_aec(CatchEnv(**config), checked=False)


def env(**config: object) -> AECEnv:
    """The AEC env with PettingZoo's standard wrappers and our input checks."""
    return to_aec(CatchEnv(**config))
